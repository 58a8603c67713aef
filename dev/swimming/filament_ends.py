"""The filament smoothing's two end treatments and its torque term, compared on a short run.

usage: python dev/swimming/filament_ends.py CONFIG.json T OUT.json VARIANT [VARIANT ...]

CONFIG: a swimmer configuration with numerics.filament_smooth_h > 0 (e.g.
dev/swimming/filament_nx512_fs0.5_VLWs.json); each VARIANT runs it for T simulated seconds from
rest with the node filter built as

    exact      filament_filter(ends="taper") in NodeFilter(keep_torque=True): the swimmer's own
    cut        ends="cut" (one-sided Gaussians near the ends), keep_torque=True
    leak       ends="taper", keep_torque=False (the fluid gets the torque Σ (Wᵀ X) × F)
    cut_leak   ends="cut", keep_torque=False: the filter's first version (62f0b69)

and records the centre of mass every 0.01 s, the speed over each 0.5 s, the torque the fluid
receives beyond the nodes' own (Σ X × (M F) − Σ X × F, every step: mean and rms), and the wall
time. OUT.json gets one entry per variant (added to what it holds), with the configuration and
provenance.
"""
import json
import os
import sys
import time

import numpy as np

from lampreyib.body import filament_filter
from lampreyib.config import SwimmerConfig
from lampreyib.ibsolver import NodeFilter
from lampreyib.store import provenance, write_json
from lampreyib.swimmer import Swimmer

VARIANTS = {"exact": ("taper", True), "cut": ("cut", True), "leak": ("taper", False), "cut_leak": ("cut", False)}


def run(cfg_dict, T, variant):
    ends, keep = VARIANTS[variant]
    cfg = SwimmerConfig.from_dict(cfg_dict)
    sig = float(cfg.numerics.filament_smooth_h)
    if not sig > 0:
        sys.exit("the configuration must set numerics.filament_smooth_h > 0")
    sw = Swimmer(cfg)
    M = NodeFilter(filament_filter(sw.body, sig * sw.grid.h, ends=ends), keep_torque=keep)
    sw.ib.node_filter = M
    torque_gap = []
    orig = sw._forces

    def spy(t, X, V):
        F = orig(t, X, V)
        G = M.forces(F, X)
        torque_gap.append(float(np.sum(X[:, 0] * (G[:, 1] - F[:, 1]) - X[:, 1] * (G[:, 0] - F[:, 0]))))
        return F

    sw.ib.force_fn = spy
    every = int(round(0.01 / sw.dt))
    ts, com = [0.0], [sw.body.centre_of_mass(sw.ib.X).tolist()]
    t0 = time.time()
    n = int(round(T / sw.dt))
    for k in range(1, n + 1):
        sw.step()
        if k % every == 0:
            ts.append(sw.t)
            com.append(sw.body.centre_of_mass(sw.ib.X).tolist())
    wall = time.time() - t0
    ts, com = np.array(ts), np.array(com)
    L = sw.body.length
    starts = np.arange(0.0, T - 1e-9, 0.5)
    U = [float(np.hypot(*(np.array([np.interp(a + 0.5, ts, com[:, j]) for j in range(2)])
                         - np.array([np.interp(a, ts, com[:, j]) for j in range(2)]))) / 0.5 / L) for a in starts]
    tg = np.array(torque_gap)
    return {"ends": ends, "keep_torque": keep, "t": ts.tolist(), "com": com.tolist(), "U_Ls_t0": starts.tolist(),
            "U_Ls": U, "torque_gap_mean": float(tg.mean()), "torque_gap_rms": float(np.sqrt(np.mean(tg ** 2))),
            "wall_s": wall}


def main():
    cfg_path, T, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
    with open(cfg_path) as f:
        cfg = json.load(f)
    for v in sys.argv[4:]:
        if v not in VARIANTS:
            sys.exit(f"unknown variant {v!r}; one of {', '.join(VARIANTS)}")
        res = run(cfg, T, v)
        rec = {}
        if os.path.exists(out):
            with open(out) as f:
                rec = json.load(f)
        rec.setdefault("variants", {})[v] = {**res, "config": cfg, "T_s": T,
                                             "provenance": provenance(cfg, res["wall_s"], {"variant": v})}
        write_json(out, rec)
        print(v, "U per 0.5 s:", " ".join(f"{u:.3f}" for u in res["U_Ls"]),
              f"torque gap rms {res['torque_gap_rms']:.3g}", f"wall {res['wall_s']:.0f} s", flush=True)


if __name__ == "__main__":
    main()

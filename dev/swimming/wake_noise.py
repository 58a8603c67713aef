"""The grid-scale noise of a run's wake, and its last vorticity frame, for the book.

usage: python dev/swimming/wake_noise.py --out figures/data/kappa/wake.npz RUN [RUN ...]

For the last `--frames` vorticity frames of each run: the rms of ω minus its 3 × 3 mean over
the rms of the 3 × 3 mean, over the cells farther than 0.1 L from every node (the body's own
vortex sheet is grid-scale by construction and is left out). A smooth wake gives a small ratio
(a resolved vortex of radius r cells gives about 1/r²); 2Δx wiggles give a ratio above 1. The
npz keeps, per run, the last frame (float16), the ratios, and the run's configuration and
provenance (JSON), with the provenance of this script's own run.
"""
import argparse
import json
import time

import numpy as np
from scipy.ndimage import binary_dilation, uniform_filter

from lampreyib.store import Run, provenance


def far_noise(w, P, h, L, nx, ny):
    m = np.zeros(w.shape, bool)
    m[np.floor(P[:, 1] / h).astype(int) % ny, np.floor(P[:, 0] / h).astype(int) % nx] = True
    far = ~binary_dilation(m, iterations=int(round(0.1 * L / h)))
    sm = uniform_filter(w, 3, mode="wrap")
    return float(np.sqrt(((w - sm)[far] ** 2).mean()) / np.sqrt((sm[far] ** 2).mean()))


p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("runs", nargs="+")
p.add_argument("--out", required=True)
p.add_argument("--frames", type=int, default=5)
a = p.parse_args()
t0 = time.time()
out = {}
for k, d in enumerate(a.runs):
    r = Run(d)
    w, tw = r["vorticity"]["w"], np.asarray(r["vorticity"]["t"])
    X, tn = r["nodes"]["X"], np.asarray(r["nodes"]["t"])
    h, L = r.metadata["grid"]["h"], r.metadata["length"]
    ny, nx = np.shape(w[0])
    ratios = []
    for i in range(len(tw) - a.frames, len(tw)):
        j = int(np.argmin(np.abs(tn - tw[i])))
        ratios.append(far_noise(np.asarray(w[i], float), np.asarray(X[j]), h, L, nx, ny))
    out[f"run{k}_frame"] = np.asarray(w[-1]).astype(np.float16)
    out[f"run{k}_t"] = np.array([tw[-1]])
    out[f"run{k}_ratios"] = np.array(ratios)
    out[f"run{k}_meta"] = np.array(json.dumps({"dir": str(d), "config": r.config, "provenance": r.provenance,
                                               "h_cm": h, "L_cm": L}))
    print(f"{d}: far-field grid-scale ratio over the last {a.frames} frames "
          + " ".join(f"{x:.3f}" for x in ratios))
out["provenance"] = np.array(json.dumps(provenance({"runs": a.runs, "frames": a.frames}, time.time() - t0)))
np.savez_compressed(a.out, **out)
print("wrote", a.out)

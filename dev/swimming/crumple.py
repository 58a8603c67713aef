"""When and why the spine crumples on the finer grid: short runs of VLWS and their spine.

usage: python dev/swimming/crumple.py WORKDIR [RECORD.json]   (from the repository root)

Each variant is the L/137 sweep's configuration (dev/swimming/sweep_nx1024_cb.json) for the code
VLWS, run for 0.5 s (``lampreyib run … --config``) with one change:

  base      none
  dt/2      numerics.dt = 2e-5 s (half the sweep's)
  passive   activation.Fmax = 1e-6 dyn/cm (the muscles pull with nothing)
  c = 0     numerics.lateral_spacing_c = 0 (the regulariser off)
  L/68      fluid.nx = 512, numerics.dt = 1e-4 s (the study's grid and step, the same numerics)
  bend C    numerics.spine_bending_c = C (the spine resists bending at the node scale with C
            times the body's target rigidity; lampreyib.body.SpineBending), C = 0.002, 0.01

two at a time, each in WORKDIR/NAME (a finished run is not run again). For every stored frame it
measures the spine's turning angle between consecutive segments (its rms and largest value
over the 641 spine nodes) and writes the series, the changes and each run's provenance to
RECORD.json (default figures/data/sweep137/crumple.json). The book's *Energetics and
kinematics* chapter reads the record.
"""
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)

from lampreyib.analysis import spine_turns  # noqa: E402
from lampreyib.store import Run, git_commit, write_json  # noqa: E402

CODE, T_END = "VLWS", 0.5
VARIANTS = {
    "base": {},
    "dt/2": {"numerics": {"dt": 2e-5}},
    "passive": {"activation": {"Fmax": 1e-6}},
    "c = 0": {"numerics": {"lateral_spacing_c": 0.0}},
    "L/68": {"fluid": {"nx": 512}, "numerics": {"dt": 1e-4}},
    "bend 0.002": {"numerics": {"spine_bending_c": 0.002}},
    "bend 0.01": {"numerics": {"spine_bending_c": 0.01}},
}


def folder(name):
    return name.replace("/", "_").replace(" ", "").replace("=", "")


def config(changes):
    c = json.load(open(os.path.join(ROOT, "dev", "swimming", "sweep_nx1024_cb.json")))
    c["code"], c["t_end"] = CODE, T_END
    for sec, kv in changes.items():
        c[sec].update(kv)
    return c


def run(workdir, name):
    d = os.path.join(workdir, folder(name))
    if os.path.exists(os.path.join(d, "run.h5")):
        return d
    os.makedirs(workdir, exist_ok=True)
    cfg = os.path.join(workdir, folder(name) + ".json")
    with open(cfg, "w") as fh:
        json.dump(config(VARIANTS[name]), fh, indent=1)
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    subprocess.run([sys.executable, "-m", "lampreyib", "run", CODE, "--profile", "paper", "--config", cfg,
                    "--out", d, "--no-progress"], check=True, env=env, cwd=ROOT)
    return d


def main(workdir, record):
    t0 = time.time()
    with ThreadPoolExecutor(2) as ex:
        dirs = dict(zip(VARIANTS, ex.map(lambda nm: run(workdir, nm), VARIANTS)))
    out = {"code": CODE, "t_end_s": T_END, "base_config": "dev/swimming/sweep_nx1024_cb.json",
           "command": "python dev/swimming/crumple.py " + " ".join(sys.argv[1:]),
           "written_at_commit": git_commit()[0], "variants": {}}
    for name, d in dirs.items():
        r = Run(d)
        t, rms, mx = spine_turns(r)
        out["variants"][name] = {"changes": VARIANTS[name], "t": t.tolist(), "turn_rms": rms.tolist(),
                                 "turn_max": mx.tolist(), "h_cm": r.metadata["grid"]["h"],
                                 "spine_nodes_per_cell": float(r.metadata["grid"]["h"] / np.mean(np.hypot(
                                     *np.diff(np.asarray(r["static"]["X0"])[np.asarray(r["static"]["midline"])], axis=0).T))),
                                 "provenance": r.provenance}
        print(f"{name:8s} spine turning angle rms at " + ", ".join(
            f"t = {tq:g} s: {np.interp(tq, t, rms):.3f}" for tq in (0.3, 0.4, 0.5)) + f" (largest {mx.max():.2f} rad)")
    out["wall_s"] = time.time() - t0

    write_json(record, out)
    print("wrote", record)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else os.path.join(ROOT, "figures", "data", "sweep137",
                                                                          "crumple.json"))

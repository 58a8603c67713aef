"""Store one frame of a full run's nodes, to show the spine's crumple below the grid scale.

usage: python dev/swimming/spine_frame.py RUN T OUT.npz

Writes the positions of every node (float64) of the frame nearest to T seconds, the node
indices of the spine (``midline``) and of the two sides, the grid spacing h and the run's
provenance (as JSON in ``provenance``: the run's own, plus the commit and time of this copy).
Compact runs keep every fourth spine node only, so the frame must come from a full run.
``python figures/_wave.py`` reads it."""
import json
import sys
import time

import numpy as np

from lampreyib.store import Run, git_commit

run_dir, t_req, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
r = Run(run_dir)
st, nodes = r["static"], r["nodes"]
if "left" not in st:
    sys.exit(f"{run_dir} is a compact run (no lateral nodes stored): give a full run")
f = int(np.argmin(np.abs(nodes["t"] - t_req)))
cfg = r.config
h = r.metadata["grid"]["h"]
prov = {"source_run": run_dir, "source_provenance": r.provenance, "code": cfg.get("code"),
        "config": cfg, "copied_by": "dev/swimming/spine_frame.py", "copied_at_commit": git_commit()[0],
        "copied": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
np.savez_compressed(out, X=np.asarray(nodes["X"][f], float), t=float(nodes["t"][f]), h_cm=h,
                    midline=np.asarray(st["midline"]), left=np.asarray(st["left"]), right=np.asarray(st["right"]),
                    provenance=json.dumps(prov))
print(f"{out}: frame t = {nodes['t'][f]:g} s of {run_dir}, {nodes['X'].shape[1]} nodes, h = {h:.4f} cm")

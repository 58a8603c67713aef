"""Every node's position, frame by frame, from a full (not compact) stored run, for freewave.py's
SHAPE_NODES: the run's whole recorded body motion, sides and spine, prescribed on a tethered body.

usage: python dev/swimming/extract_nodes.py RUN OUT.npz
Writes t (frames,), X (frames, nodes, 2) float32 in cm (the run's own frames: 50 per second for
the paper profile), X0 (the straight body's nodes) and a JSON provenance record: the run's
configuration and provenance, and this tree's git commit."""
import json
import sys

import numpy as np

from lampreyib.store import Run, provenance

run_dir, out = sys.argv[1], sys.argv[2]
r = Run(run_dir)
X = np.asarray(r["nodes"]["X"], dtype=np.float32)
t = np.asarray(r["nodes"]["t"], dtype=float)
X0 = np.asarray(r["static"]["X0"], dtype=float)
if X.shape[1] != X0.shape[0]:
    sys.exit(f"{run_dir} stores {X.shape[1]} of the body's {X0.shape[0]} nodes: a compact run; use the full run")
rec = {"source_run": run_dir, "source_config": r.config, "source_provenance": r.provenance,
       "extract": provenance({"script": "dev/swimming/extract_nodes.py", "run": run_dir}, 0.0)}
np.savez_compressed(out, t=t, X=X, X0=X0, provenance=np.array(json.dumps(rec)))
print(f"wrote {out}: {t.size} frames of {X.shape[1]} nodes, t = {t[0]:g}–{t[-1]:g} s")

"""How much node-scale bending the spine needs: the buckling of the passive body held in
equilibrium by the muscles' tension, without fluid.

usage: python dev/swimming/spine_buckling.py [RECORD.json]   (from the repository root)

For each muscle tension f·Fmax·taper on every active lateral link of both sides (f = 0.25, 0.5,
1; Fmax the study's), the body is solved to static equilibrium (body.solve_static: the sides
in tension, the spine compressed), and the tangent stiffness of links and tensions there
(Structure.stiffness_matrix) is diagonalised densely. It records the spine's largest
compressive strain, the number of negative modes (below −1e-9 of the largest eigenvalue; the
three rigid modes are round-off) with SpineBending c = 0, and the smallest c that leaves none
(bisection in log c to a factor 1.1). Writes RECORD.json (default
figures/data/sweep137/spine_buckling.json) with its provenance; the book's *Energetics*
chapter reads it.
"""
import os
import platform
import sys
import time

import numpy as np
import scipy.linalg as sl

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)

from lampreyib import body as B  # noqa: E402
from lampreyib.config import profile  # noqa: E402
from lampreyib.store import git_commit, write_json  # noqa: E402
from lampreyib.swimmer import Swimmer  # noqa: E402


def study_fmax():
    cfg = profile("quick", "VLWS")
    return float(Swimmer(cfg, check_dt=False).Fmax)


def prestressed(body, tension):
    st = body.structure
    T = np.zeros(st.n_links)
    for side in ("left", "right"):
        T[body.links[side]] = tension * body.taper * body.active
    X, info = B.solve_static(body, st.forces(body.X0, link_tension=T) - st.forces(body.X0))
    return X, T, info


def main(record):
    t0 = time.time()
    body = B.build_body()
    st = body.structure
    fmax = study_fmax()
    rows = []
    for f in (0.25, 0.5, 1.0):
        X, T, info = prestressed(body, f * fmax)
        strain = st.link_lengths(X)[body.links["midline"]] / st.link_R[body.links["midline"]] - 1.0
        K = st.stiffness_matrix(X, link_tension=T).toarray()

        def n_negative(c):
            Kc = K + B.SpineBending(body, c).stiffness_matrix().toarray() if c > 0 else K
            w = sl.eigh(Kc, eigvals_only=True)
            return int(np.sum(w < -1e-9 * np.abs(w).max())), float(w[0])

        n0, w0 = n_negative(0.0)
        lo, hi = 1e-5, 0.1
        assert n_negative(hi)[0] == 0 and n_negative(lo)[0] > 0
        while hi / lo > 1.1:
            mid = np.sqrt(lo * hi)
            if n_negative(mid)[0] == 0:
                hi = mid
            else:
                lo = mid
        eps = float(-strain.min())
        rows.append({"tension_of_Fmax": f, "spine_strain_min": float(strain.min()), "static_residual": info["residual"],
                     "negative_modes_c0": n0, "lowest_eigenvalue_c0": w0, "c_crit_low": lo, "c_crit_high": hi,
                     "c_crit_over_eps2": float(np.sqrt(lo * hi) / eps ** 2),
                     "negative_modes_c0.01": n_negative(0.01)[0]})
        print(f"f = {f}: spine strain {strain.min():.4f}, {n0} negative modes at c = 0; "
              f"none from c = {lo:.3g}–{hi:.3g} ({np.sqrt(lo * hi) / eps ** 2:.2f} ε²); at c = 0.01: "
              f"{rows[-1]['negative_modes_c0.01']}")
    commit, dirty = git_commit()
    out = {"Fmax": fmax, "rows": rows, "command": "python dev/swimming/spine_buckling.py " + " ".join(sys.argv[1:]),
           "provenance": {"git_commit": commit, "dirty": dirty, "wall_s": time.time() - t0,
                          "machine": platform.node(), "python": platform.python_version()}}

    write_json(record, out)
    print("wrote", record)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "figures", "data", "sweep137", "spine_buckling.json"))

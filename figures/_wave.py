"""How steady the body-wave measures of the stored runs are under the tracker's settings.

For each stored run (a full or compact run folder): the wavelength and the wave speed of
lampreyib.kinematics.body_wave over the analysis window, on the curve lampreyib.analysis uses
(kinematics.centreline), with the crest tracker's default settings and with each setting moved
(every second frame only, a reach of 0.1 or 0.25 L between frames, tracks of at least 0.2 or
0.5 L), and with the earlier estimator (method "lag") at lag_s = 0.05, 0.1 and 0.2 s. The
book's *Energetics and kinematics* chapter shows the table; ``python figures/_wave.py [DIR ...]``
prints it (default: the stiff and σ codes of figures/data/nobend, nobendB and sweep137), and
``python figures/_wave.py --groups`` the reproduction table's body-wave rows under both estimators.

The second part reads one frame of a full finer-grid run, committed with its provenance by
``dev/swimming/spine_frame.py`` (figures/data/sweep137/spine_frame_V00S.npz), and measures how
much the body's spine crumples below the grid scale.
"""
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if os.path.dirname(HERE) not in sys.path:
    sys.path.insert(0, os.path.dirname(HERE))

DATA = os.path.join(HERE, "data")
SPINE_FRAME = os.path.join(DATA, "sweep137", "spine_frame_V00S.npz")

#: (label, body_wave keyword arguments, frame stride): the default first
TRACKER = [("default", {}, 1), ("every 2nd frame", {}, 2), ("reach 0.1 L", {"reach_L": 0.1}, 1),
           ("reach 0.25 L", {"reach_L": 0.25}, 1), ("tracks ≥ 0.2 L", {"min_span": 0.2}, 1),
           ("tracks ≥ 0.5 L", {"min_span": 0.5}, 1)]
LAGS = (0.05, 0.1, 0.2)


def wave_input(run, skip_cycles=6):
    """(t, centreline, L, t0, t1) of a stored run (a folder or a lampreyib.store.Run): what
    lampreyib.analysis hands to body_wave."""
    from lampreyib import analysis as an
    from lampreyib import kinematics as kin
    from lampreyib.store import Run

    r = run if isinstance(run, Run) else Run(run)
    n = r["nodes"]
    t = n["t"]
    w0, w1 = an.analysis_window(float(t[-1]), r.config["activation"]["period"], skip_cycles)
    return t, kin.centreline(n["X"], r["static"]), r.metadata["length"], w0, w1


def measure(run_dir, skip_cycles=6):
    """Wave measures of one run: {'wavelength_L', 'v_act_Ls', 'tracks': {label: L/s},
    'lag': {lag_s: L/s}}; None where the window holds no travelling wave."""
    from lampreyib import kinematics as kin
    from lampreyib.errors import LampreyError
    from lampreyib.store import Run

    r = Run(run_dir)
    t, X, L, w0, w1 = wave_input(r, skip_cycles)
    out = {"v_act_Ls": r.config["activation"]["v_act_Ls"], "tracks": {}, "lag": {}}
    # a setting under which no crest qualifies (e.g. none travels 0.5 L) gives NaN
    for lab, kw, stride in TRACKER:
        try:
            lam, c = kin.body_wave(t[::stride], X[::stride], L, w0, w1, **kw)
        except LampreyError:
            if lab == "default":
                return None
            lam = c = np.nan
        out["tracks"][lab] = c / L
        if lab == "default":
            out["wavelength_L"] = lam / L
    for g in LAGS:
        try:
            out["lag"][g] = kin.body_wave(t, X, L, w0, w1, method="lag", lag_s=g)[1] / L
        except LampreyError:
            out["lag"][g] = np.nan
    return out


def spread(values, v_act):
    """max − min of the phase lags 1 − c/V_act over the finite wave speeds of ``values``."""
    lags = [1 - c / v_act for c in values if np.isfinite(c)]
    return max(lags) - min(lags)


def stored_runs(roots=("nobend", "nobendB", "sweep137")):
    """[(set name, code, folder)] of the stiff and σ runs stored under figures/data/ROOT."""
    from lampreyib.codes import SPRING_SOFT, parse_code
    from lampreyib.reproduction import available, run_path

    out = []
    for root in roots:
        d = os.path.join(DATA, root)
        for c in available(d):
            if parse_code(c).spring != SPRING_SOFT:
                out.append((root, c, run_path(c, d)))
    return out


def run_dirs(roots=("nobend", "nobendB", "sweep137")):
    """{(set name, code): folder} of :func:`stored_runs`."""
    return {(r, c): d for r, c, d in stored_runs(roots)}


def spine(path=SPINE_FRAME):
    """Crumple of the spine in one stored frame of a full run: per curve (the spine's nodes,
    every fourth of them, one side, the centreline between the sides) the rms and largest
    turning angle between consecutive segments (rad) and the rms offset of each node from the
    midpoint of its two neighbours (cm); plus the frame's time, the grid spacing h (cm) and
    the frame's arrays."""
    from lampreyib.kinematics import turning_angles

    z = np.load(path, allow_pickle=False)
    X = z["X"]
    curves = {"spine (all nodes)": X[z["midline"]], "spine, every 4th node": X[z["midline"][::4]],
              "left side": X[z["left"]], "centreline between the sides": 0.5 * (X[z["left"]] + X[z["right"]])}
    out = {}
    for k, P in curves.items():
        d = np.diff(P, axis=0)
        turn = turning_angles(P)
        off = np.hypot(*(P[1:-1] - 0.5 * (P[2:] + P[:-2])).T)
        out[k] = {"nodes": P.shape[0], "turn_rms": float(np.sqrt(np.mean(turn ** 2))),
                  "turn_max": float(np.abs(turn).max()), "offset_rms_cm": float(np.sqrt(np.mean(off ** 2))),
                  "spacing_cm": float(np.mean(np.hypot(d[:, 0], d[:, 1])))}
    return {"t": float(z["t"]), "h_cm": float(z["h_cm"]), "curves": out, "X": X,
            "midline": z["midline"], "left": z["left"], "right": z["right"]}


def spine_turning(run_dir, t0=6.0, t1=10.0):
    """Median over the frames in [t0, t1] of the rms turning angle (rad) between consecutive
    segments of the stored spine nodes of a run (every fourth node in a compact run): about
    0.02 rad for a smooth swimming body there, far more where the spine has buckled."""
    from lampreyib.analysis import spine_turns

    t, rms, _ = spine_turns(run_dir)
    return float(np.median(rms[(t >= t0) & (t <= t1)]))


def link_strains(path=SPINE_FRAME):
    """{link family: (min, rms, max) of length / rest length − 1} in the stored frame, for the
    links of the wide body (the sweep's body)."""
    from lampreyib.body import BodyConfig, build_body

    X = np.load(path, allow_pickle=False)["X"]
    body = build_body(BodyConfig(width_profile="wide"))
    st = body.structure
    if st.n_nodes != X.shape[0]:
        raise ValueError(f"{path}: {X.shape[0]} nodes, the default body has {st.n_nodes}")
    out = {}
    for name, sel in body.links.items():
        idx = np.arange(st.n_links)[sel]
        R = st.link_R[idx]
        e = np.hypot(*(X[st.link_a[idx]] - X[st.link_b[idx]]).T)[R > 0] / R[R > 0] - 1
        if e.size:
            out[name] = (float(e.min()), float(np.sqrt(np.mean(e ** 2))), float(e.max()))
    return out


def group_means(roots=("nobend", "nobendB")):
    """The reproduction table's body-wave rows (lampreyib.reproduction.table: group means of the
    wave speed, wavelength and phase lag) for each stored set, with the crest tracker and with the
    first releases' estimator (body_wave(method="lag", min_rel=0.2)): {set: {key: (paper, now,
    before)}}."""
    import functools

    from lampreyib import kinematics as kin
    from lampreyib import reproduction as R

    keys = ("c_stiff", "lam_stiff", "lag_stiff", "lam_soft", "lag_soft")
    out = {}
    for root in roots:
        d = os.path.join(DATA, root)
        now = {r["key"]: r for r in R.table(d) if r["key"] in keys}
        orig = kin.body_wave
        kin.body_wave = functools.partial(orig, method="lag", min_rel=0.2)
        try:
            old = {r["key"]: r for r in R.table(d) if r["key"] in keys}
        finally:
            kin.body_wave = orig
        out[root] = {k: (now[k]["paper"], now[k]["ours"], old[k]["ours"]) for k in keys if k in now}
    return out


def main(dirs=None):
    items = [("", os.path.basename(d.rstrip("/")), d) for d in dirs] if dirs else stored_runs()
    labs = [lab for lab, _, _ in TRACKER]
    print(f"{'set':9s} {'code':5s} {'λ (L)':>6s} " + " ".join(f"{lab:>15s}" for lab in labs)
          + " " + " ".join(f"{'lag_s ' + format(g, 'g'):>10s}" for g in LAGS) + "  lag spread: tracks, lag_s")
    for root, c, d in items:
        m = measure(d)
        if m is None:
            print(f"{root:9s} {c:5s} no travelling wave in the window")
            continue
        print(f"{root:9s} {c:5s} {m['wavelength_L']:6.3f} " + " ".join(f"{m['tracks'][lab]:15.3f}" for lab in labs)
              + " " + " ".join(f"{m['lag'][g]:10.3f}" for g in LAGS)
              + f"  {spread(m['tracks'].values(), m['v_act_Ls']):.3f}, {spread(m['lag'].values(), m['v_act_Ls']):.3f}")
    if os.path.exists(SPINE_FRAME):
        sp = spine()
        print(f"\nspine crumple, {os.path.relpath(SPINE_FRAME, HERE)} (t = {sp['t']:g} s, h = {sp['h_cm']:.4f} cm):")
        for k, v in sp["curves"].items():
            print(f"  {k:30s} {v['nodes']:4d} nodes, {v['spacing_cm']:.4f} cm apart: turning angle rms {v['turn_rms']:.3f}, "
                  f"max {v['turn_max']:.2f} rad; node offset rms {1e4 * v['offset_rms_cm']:.0f} µm")
        print("  link strains (length / rest length − 1; the links of rest length 0, at the tips, left out):")
        for k, (lo, rms, hi) in link_strains().items():
            print(f"    {k:12s} {100 * lo:+6.1f} … {100 * hi:+5.1f} %, rms {100 * rms:.1f} %")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--groups"]:
        for root, rows in group_means().items():
            for k, (paper, now, before) in rows.items():
                print(f"{root:7s} {k:10s} paper {paper:<6g} crest tracker {now:.3f}   first estimator {before:.3f}")
    else:
        main(sys.argv[1:] or None)

"""Figure data: the numbers Figs. 7–11 and Movies S1–S3 draw, read from the stored runs of the
data root (figures/_common.data_root(): $LAMPREYIB_DATA or figures/data/paper).

Only what the model guarantees is asserted (finiteness, Pc = λ·α·Caf, the bounds of the
factors and of Caf, the movie's duration), not the paper's results. A test whose runs are not
under the data root is skipped with the missing codes named. Well under a minute.
"""
import math
import os
import sys

import numpy as np
import pytest

from lampreyib.config import SwimmerConfig

FIGURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "figures")
if FIGURES not in sys.path:
    sys.path.insert(0, FIGURES)

import _common  # noqa: E402
import _hydro  # noqa: E402
import _sweep137  # noqa: E402
import fig07_muscle_state as f7  # noqa: E402
import fig09_peak_force as f9  # noqa: E402
import fig10_cot_heatmap as f10  # noqa: E402
from lampreyib.codes import ALL, parse_code  # noqa: E402
from lampreyib.errors import LampreyError  # noqa: E402
from lampreyib.muscle import MuscleParams  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore:.*stored under.*:UserWarning")


def present(codes):
    return [parse_code(c).name for c in codes
            if os.path.exists(os.path.join(_common.run_dir(c), "run.h5"))]


def need(codes, all_of=True):
    """The codes present under the data root; skip naming the missing ones (all of them
    needed, or at least one)."""
    have = present(codes)
    miss = [parse_code(c).name for c in codes if parse_code(c).name not in have]
    if (all_of and miss) or not have:
        pytest.skip(f"no run under {_common.data_root()} for: {', '.join(miss)}")
    return have


def params(run):
    return MuscleParams(**run.config.get("muscle", {}))


def test_cot_table_has_24_finite_positive_entries():
    need(ALL)
    table = f10.cot_table()
    assert sorted(table) == sorted(ALL)
    for c, row in table.items():
        for k in ("CoT", "CP", "U_Ls", "A_L"):
            assert math.isfinite(row[k]) and row[k] > 0, (c, k, row[k])
    assert f10.cot_table() is not table and f10.cot_table()[ALL[0]] is table[ALL[0]]  # cached per file


def test_cot_table_matches_what_is_present():
    have = need(ALL, all_of=False)
    table = f10.cot_table()
    assert sorted(table) == sorted(have)
    assert sorted(f10.missing_codes()) == sorted(set(ALL) - set(have))
    for row in table.values():
        assert math.isfinite(row["CoT"]) and row["CoT"] > 0
        assert math.isfinite(row["CP"]) and row["CP"] > 0


@pytest.mark.parametrize("code", ["000S", "VLWσ"])
def test_muscle_state_within_the_model_bounds(code):
    need([code])
    run = f7.load(code)
    p = params(run)
    m = run["muscle"]
    Caf, lam, alpha, Pc = (np.asarray(m[k], float) for k in ("Caf", "lam", "alpha", "Pc"))
    for a in (Caf, lam, alpha, Pc):
        assert np.all(np.isfinite(a))
    assert Caf.min() >= -1e-6 and Caf.max() <= p.C + 1e-6
    assert lam.min() >= p.lambda_min - 1e-6 and lam.max() <= p.lambda_max + 1e-6
    assert alpha.min() >= p.alpha_min - 1e-6 and alpha.max() <= p.alpha_max + 1e-6
    np.testing.assert_allclose(Pc, lam * alpha * Caf, atol=1e-5)      # Eq. 8, Pc = λ α Caf
    sw = parse_code(run.config["code"])                                # the switches the run had
    if not sw.L:
        np.testing.assert_allclose(lam[1:], 1.0, atol=1e-6)
    if not sw.V:
        np.testing.assert_allclose(alpha[1:], 1.0, atol=1e-6)


def test_peak_normalized_force_is_bounded():
    have = need(f9.SWIMMERS, all_of=False)
    for c in have:
        run = f7.load(c)
        p = params(run)
        out = f9.peak_force(run)
        assert out["mean"].shape == (f9.N_REGIONS,) and np.all(out["n"] > 0)
        assert np.all(np.isfinite(out["mean"])) and np.all(np.isfinite(out["peak"]))
        assert out["peak"].min() >= 0
        assert out["peak"].max() <= p.lambda_max * p.alpha_max * (1 + 1e-3)   # Caf ≤ 1 (Eq. 10)
        assert np.all(np.diff(out["edges"]) > 0) and out["edges"][-1] == pytest.approx(1.0)
        L = run.metadata["length"]
        force = np.asarray(run["muscle"]["force"], float)
        taper = np.asarray(run["static"]["taper"], float)
        from lampreyib.activation import fmax_of
        Fmax = fmax_of(run.config, run.metadata)
        scale = force[1:].max() / Fmax
        np.testing.assert_allclose(force[1:] / (Fmax * taper), run["muscle"]["Pc"][1:], atol=1e-2 * max(1, scale))
        assert out["s"].min() * L >= run.config.get("body", {}).get("head_passive", 0.12) * L - 1e-9


def test_fig07_midbody_series_and_window():
    need(["000S", "VLWσ"])
    runs = [f7.load(c) for c in ("000S", "VLWσ")]
    a, b, note = f7.common_window(runs, 7.0, 9.0)
    tm = [np.asarray(r["muscle"]["t"]) for r in runs]
    covered = all(t[0] <= 7.0 + 1e-6 and t[-1] >= 9.0 - 1e-6 for t in tm)
    if covered:
        assert (a, b) == (7.0, 9.0) and note == ""
    else:                                                              # the last 2 s all runs share
        assert "not in the muscle output" in note
        assert b == pytest.approx(min(t[-1] for t in tm)) and 0 < b - a <= 2.0 + 1e-9
    for r in runs:
        s = f7.midbody_series(r, a, b)
        assert s["n"] > 0 and s["n_opp"] > 0
        assert s["t"][0] >= a - 1e-9 and s["t"][-1] <= b + 1e-9
        for k in ("lc", "lam", "vc", "alpha", "m", "Caf", "Pc", "Pc_opp"):
            assert np.all(np.isfinite(s[k])), k
        assert s["active"].any() and not s["active"].all()
        assert np.all(s["m"] >= 1 - 1e-6)                              # m starts at 1 and only grows above it
    with pytest.raises(LampreyError, match="no muscle samples"):
        f7.midbody_series(runs[0], -5.0, -4.0)


def test_missing_code_is_a_clear_error(tmp_path):
    with pytest.raises(LampreyError, match="no finished run of VL00"):
        f7.load("VL00", root=str(tmp_path))
    assert f10.cot_table(root=str(tmp_path)) == {}
    assert sorted(f10.missing_codes(root=str(tmp_path))) == sorted(ALL)


def test_movie_duration_matches_the_vorticity_span(tmp_path):
    import movies
    code = need(["000S", "VLWσ"], all_of=False)[0]
    run = f7.load(code)
    if "vorticity" not in run:
        pytest.skip(f"the run of {code} under {_common.data_root()} holds no vorticity frames")
    t = np.asarray(run["vorticity"]["t"])
    path = movies.make_movie(str(tmp_path / "m.webm"), (code,), size=(320, 136), progress=False, max_mb=None)
    info = movies.check_video(path)
    assert info["frames"] == t.size and info["fps"] == pytest.approx(movies.FPS)
    span = t[-1] - t[0]
    assert info["frames"] / info["fps"] == pytest.approx(span, rel=0.05)
    with pytest.raises(LampreyError, match="empty or missing"):
        movies.check_video(str(tmp_path / "none.webm"))


def test_swimmers_without_v_l_w_do_not_depend_on_the_spring():
    """With V, L and W off the muscle force is Caf, a function of the stimulus alone, so the
    series spring cannot matter: 000S, 000σ and 0000 are the same swimmer, and their stored
    runs (same configuration otherwise, same machine) agree to the bit in the centre of mass
    and the work. With V on, the spring matters: V00S and V000 differ."""
    from lampreyib.store import Run

    have = need(["000S", "000σ", "0000"])
    runs = [Run(_common.run_dir(c)) for c in have]
    ref = runs[0]["energy"]
    for r in runs[1:]:
        e = r["energy"]
        for k in ("com", "W_pos", "W_neg"):
            assert np.array_equal(np.asarray(ref[k]), np.asarray(e[k])), (r.config["code"], k)
    if present(["V00S", "V000"]) == ["V00S", "V000"]:
        a, b = Run(_common.run_dir("V00S"))["energy"], Run(_common.run_dir("V000"))["energy"]
        assert not np.array_equal(np.asarray(a["com"]), np.asarray(b["com"]))


DATA = os.path.join(os.path.dirname(FIGURES), "figures", "data")
# what a side study may change against the study's configuration (the second set without the spine bending, nobendB)
SIDE_STUDIES = {
    "domain": {("fluid", "Lx_L"), ("fluid", "Ly_L"), ("fluid", "nx"), ("fluid", "head_x_L"), ("t_end",)},
    "resolution": {("fluid", "nx"), ("numerics", "dt"), ("numerics", "muscle_rate_smooth_h"), ("t_end",)},
    "spacing": {("fluid", "nx"), ("numerics", "dt"), ("numerics", "lateral_spacing_c"), ("numerics", "link_damping_s"),
                ("numerics", "muscle_rate_filter_s"), ("t_end",), ("fluid", "fft"), ("numerics", "spine_bending_c")},
    # the 24 codes on L/137 with both regularisations (dev/swimming/sweep_nx1024_cb.json), as far as run
    "sweep137": {("fluid", "nx"), ("numerics", "dt"), ("numerics", "lateral_spacing_c"), ("numerics", "link_damping_s"),
                 ("numerics", "muscle_rate_filter_s"), ("t_end",), ("fluid", "fft")},
    # some of those codes again with the spine's node-scale bending (dev/swimming/sweep_nx1024_cbs.json)
    "spine137": {("fluid", "nx"), ("numerics", "dt"), ("numerics", "lateral_spacing_c"), ("numerics", "link_damping_s"),
                 ("numerics", "muscle_rate_filter_s"), ("t_end",), ("fluid", "fft"), ("numerics", "spine_bending_c")},
    # further runs of some of those with scipy.fft (dev/swimming/sweep_nx1024_cbs_scipy.json)
    "spine137B": {("fluid", "nx"), ("numerics", "dt"), ("numerics", "lateral_spacing_c"), ("numerics", "link_damping_s"),
                  ("numerics", "muscle_rate_filter_s"), ("t_end",), ("fluid", "fft"), ("numerics", "spine_bending_c")},
    # further runs of some codes of the study with the spine's node-scale bending (the paper
    # profile, figures/data/paper): 000S from kernels that round differently, and replicates with
    # scipy.fft (dev/swimming/sweep_nx512_bend*.json)
    "spine68": {("numerics", "spine_bending_c")},
    "spine68B": {("numerics", "spine_bending_c"), ("fluid", "fft")},
    # the spacing study's 10-s L/68 runs with centred advection
    "kappa": {("numerics", "lateral_spacing_c"), ("numerics", "link_damping_s"), ("numerics", "muscle_rate_filter_s"),
              ("t_end",), ("fluid", "fft"), ("fluid", "kappa")},
    # the paper profile with the filament smoothing (figures/_filament.py), and VLWσ with other
    # smoothings, shorter, and on L/137 (its grid and time step)
    "filament": {("numerics", "spine_bending_c"), ("numerics", "filament_smooth_h")},
    "filament_sigma": {("numerics", "spine_bending_c"), ("numerics", "filament_smooth_h"), ("t_end",), ("fluid", "nx"),
                       ("numerics", "dt")},
    # the paper profile with the fluid seeing the body at a fraction of its width
    # (numerics.coupling_width; dev/swimming/README.md, twenty-third round)
    # (at coupling_width 0, the spine alone, with a smaller time step)
    "width": {("numerics", "spine_bending_c"), ("numerics", "coupling_width"), ("numerics", "dt")},
    # and ensembles of two codes so (the nodes displaced at t = 0 by 1e-9 h, one seed per member)
    "width_ens": {("numerics", "spine_bending_c"), ("numerics", "coupling_width"), ("numerics", "perturb_nodes_h"),
                  ("numerics", "perturb_seed")},
    # 3-s runs of VLWσ with the coupling width and the time step, the muscles' rate filter, their
    # rate's smoothing along the sides or the link damping changed
    "width_short": {("numerics", "spine_bending_c"), ("numerics", "coupling_width"), ("t_end",), ("numerics", "dt"),
                    ("numerics", "muscle_rate_filter_s"), ("numerics", "muscle_rate_smooth_h"),
                    ("numerics", "link_damping_s")},
    # the ensembles of seven codes (figures/_ensemble.py): the paper profile with the nodes
    # displaced at t = 0 by 1e-9 h, one seed per member
    "ensemble": {("numerics", "spine_bending_c"), ("numerics", "perturb_nodes_h"), ("numerics", "perturb_seed")},
    # the paper profile with a softer body (body.E a fraction of the paper's 0.76 MPa;
    # dev/swimming/README.md, twenty-fourth round), and an ensemble of VLWσ so
    "young": {("numerics", "spine_bending_c"), ("body", "E")},
    "young_ens": {("numerics", "spine_bending_c"), ("body", "E"), ("numerics", "perturb_nodes_h"),
                  ("numerics", "perturb_seed")},
    # the same ensembles of VLWσ and 000S with half the time step
    "ensemble_dt5e-05": {("numerics", "spine_bending_c"), ("numerics", "perturb_nodes_h"), ("numerics", "perturb_seed"),
                         ("numerics", "dt")},
}


def _flat(d, pre=()):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, pre + (k,)))
        else:
            out[pre + (k,)] = v
    return out


def test_committed_study_is_the_paper_profile():
    """figures/data/paper is the study the book's Results read as `lampreyib run CODE --profile
    paper` on the wide body: every stored run there has exactly that profile's configuration with
    the wide body (its code the one it is filed under; an entry the stored configuration lacks
    reads as its default, a missing width profile as the wide one) and carries its
    provenance. The study's earlier sets (nobend, nobendB) differ from it in the spine's bending
    only, and the first also in the FFT library (scipy.fft)."""
    from lampreyib.config import profile
    from lampreyib.store import Run

    root = os.path.join(DATA, "paper")
    if not os.path.isdir(root):
        pytest.skip(f"no {root}")
    # an entry a stored configuration lacks has its default, but fluid.fft: the runs stored before
    # that setting existed used scipy.fft (lampreyib.config.FluidConfig), and body.width_profile:
    # they were written before there was one, on the wide body
    dflt = {**_flat(SwimmerConfig().to_dict()), ("fluid", "fft"): "scipy", ("body", "width_profile"): "wide"}
    n = 0
    for c in ALL:
        d = _common.run_dir(c, root)
        if not os.path.exists(os.path.join(d, "run.h5")):
            continue
        r = Run(d)
        assert r.provenance.get("git_commit") and r.provenance.get("wall_s"), c
        # the stored study is the paper profile on the wide body
        a, b = _flat(r.config), _flat(profile("paper", c).to_dict())
        b[("body", "width_profile")] = "wide"
        changed = {k for k in set(a) | set(b) if a.get(k, dflt.get(k)) != b.get(k, dflt.get(k))}
        assert not changed, (c, changed)
        n += 1
        for old, allowed in (("nobend", {("numerics", "spine_bending_c"), ("fluid", "fft")}),
                             ("nobendB", {("numerics", "spine_bending_c")})):
            od = _common.run_dir(c, os.path.join(DATA, old))
            if os.path.exists(os.path.join(od, "run.h5")):
                o = _flat(Run(od).config)
                ch = {k for k in set(a) | set(o) if a.get(k, dflt.get(k)) != o.get(k, dflt.get(k))}
                assert ch <= allowed, (c, old, ch - allowed)
    assert n > 0


@pytest.mark.parametrize("study", sorted(SIDE_STUDIES))
def test_side_study_runs_differ_from_the_study_only_where_they_say(study):
    """The book compares the domain and grid studies' runs with the study's run of the same
    code as 'the same but for the domain' ('the grid, time step and rate smoothing'; 'the grid,
    time step, spacing regulariser, link damping and rate filter', and for a second run the FFT
    library, a round-off perturbation as between the study's two sets; the advection scheme's κ
    for the centred-advection runs). Each
    stored run (and each failed run's configuration) must differ from the study's
    configuration in those entries only, and at the same grid spacing for the domain study; a
    finished run carries its provenance (git commit, wall time)."""
    from lampreyib.store import Run

    root = os.path.join(DATA, study)
    if not os.path.isdir(root):
        pytest.skip(f"no {root}")
    names = sorted(os.listdir(root))
    assert names
    for name in names:
        d = os.path.join(root, name)
        if not os.path.isdir(d):   # e.g. kappa/wake.npz, measured from the runs
            continue
        if os.path.exists(os.path.join(d, "run.h5")):
            r = Run(d)
            cfg = r.config
            assert r.provenance.get("git_commit") and r.provenance.get("wall_s"), name
        else:
            cfg = _common.read_json(os.path.join(d, "config.json"))
            assert _common.read_json(os.path.join(d, "FAILED.json"))["log"], name
        ref = Run(_common.run_dir(cfg["code"], os.path.join(DATA, "nobendB"))).config
        a, b = _flat(cfg), _flat(ref)
        # an entry that one configuration lacks (written before the entry existed) has its default
        dflt = _flat(SwimmerConfig().to_dict())
        changed = {k for k in set(a) | set(b) if a.get(k, dflt.get(k)) != b.get(k, dflt.get(k))}
        assert changed <= SIDE_STUDIES[study], (name, changed - SIDE_STUDIES[study])
        if study == "domain":
            assert math.isclose(a[("fluid", "Lx_L")] / a[("fluid", "nx")], b[("fluid", "Lx_L")] / b[("fluid", "nx")]), name


def test_finer_grid_runs_share_the_sweep_configuration():
    """The Results chapter reads the codes on L/137 (figures/_sweep137.py) as one configuration,
    dev/swimming/sweep_nx1024_cb.json, with only the code changed: every run it reads, VLWσ's two
    runs of the spacing study included, must have exactly that configuration, and each must be
    the code it is filed under."""
    from lampreyib.store import Run

    rs = _sweep137.runs()
    if not rs:
        pytest.skip(f"no finished runs under {_sweep137.ROOT}")
    ref = _flat(_sweep137.sweep_config())
    for d in list(rs.values()) + [p for p in _sweep137.VLWS_RUNS if os.path.exists(os.path.join(p, "run.h5"))]:
        cfg = Run(d).config
        a = _flat(cfg)
        changed = {k for k in set(a) | set(ref) if a.get(k) != ref.get(k)}
        assert changed <= {("code",)}, (d, changed)
    for c, d in rs.items():
        assert parse_code(Run(d).config["code"]).name == c, d


def test_bending_runs_differ_from_the_finer_grid_runs_by_the_bending_only():
    """The Results chapter sets the runs of figures/data/spine137 beside the same codes of
    figures/data/sweep137 as 'the same but for the spine's bending': each must have exactly
    dev/swimming/sweep_nx1024_cbs.json's configuration but for the code, and that file must be
    the sweep's configuration with numerics.spine_bending_c > 0 added."""
    from lampreyib.store import Run

    pairs = _sweep137.bending_pairs()[1]
    if not pairs:
        pytest.skip(f"no runs under {_sweep137.BEND_ROOT}")
    ref = _flat(_sweep137.sweep_config(_sweep137.BEND_CONFIG))
    base = _flat(_sweep137.sweep_config())
    assert {k for k in set(ref) | set(base) if ref.get(k) != base.get(k)} == {("numerics", "spine_bending_c")}
    assert ref[("numerics", "spine_bending_c")] > 0
    for c, (d0, d1) in pairs.items():
        a = _flat(Run(d1).config)
        assert {k for k in set(a) | set(ref) if a.get(k) != ref.get(k)} <= {("code",)}, d1
        assert parse_code(Run(d1).config["code"]).name == c, d1
        assert Run(d1).provenance.get("git_commit") and Run(d1).provenance.get("wall_s"), d1


def test_finer_grid_bending_replicates_differ_by_the_fft_only():
    """The Results chapter's table of the paper's two swimmers reads figures/data/spine137B as
    further runs of the codes of figures/data/spine137, round-off apart: each must have exactly
    dev/swimming/sweep_nx1024_cbs_scipy.json's configuration but for the code, that file must be
    sweep_nx1024_cbs.json with scipy.fft instead of FFTW, and each run must carry its provenance."""
    from lampreyib.store import Run

    rs = _sweep137.runs(_sweep137.BEND137B)
    if not rs:
        pytest.skip(f"no runs under {_sweep137.BEND137B}")
    ref = _flat(_sweep137.sweep_config(_sweep137.BEND137B_CONFIG))
    base = _flat(_sweep137.sweep_config(_sweep137.BEND_CONFIG))
    assert {k for k in set(ref) | set(base) if ref.get(k) != base.get(k)} == {("fluid", "fft")}
    assert (base[("fluid", "fft")], ref[("fluid", "fft")]) == ("fftw", "scipy")
    for c, d in rs.items():
        r = Run(d)
        a = _flat(r.config)
        assert {k for k in set(a) | set(ref) if a.get(k) != ref.get(k)} <= {("code",)}, d
        assert parse_code(r.config["code"]).name == c, d
        assert r.provenance.get("git_commit") and r.provenance.get("wall_s"), d


HYDRO = _hydro.DATA


def test_hydro_records_are_what_the_book_says():
    """The towed-body and prescribed-wave runs of the Body chapter (dev/swimming/hydro_batch.sh):
    each carries its provenance; the tow's Reynolds number and Blasius reference follow from its
    configuration (to 1e-12); the drag is positive once the ramp is over (the fluid resists a
    body towed through it at constant speed); and the prescribed-wave body followed the stated
    kinematics (rms tracking error below 1 % of the tail amplitude), so its speeds are those of
    that wave; a wave with a stored run's envelope swam with that run's envelope as measured now."""
    recs = _hydro.load()
    if not recs:
        pytest.skip(f"no records under {HYDRO}")
    for name, r in recs.items():
        c, s, p = r["config"], r["series"], r["provenance"]
        assert p.get("git_commit") and p.get("wall_s", 0) > 0, name
        assert math.isclose(c["h_cm"] * c["nx"], c["Lx_cm"], rel_tol=1e-12), name
        if c["kind"] == "tow":
            Re = c["U_cms"] * c["L_cm"] * c["rho"] / c["mu"]
            assert math.isclose(c["Re"], Re, rel_tol=1e-12), name
            assert math.isclose(c["blasius_drag"], 2 * 0.664 * c["rho"] * c["U_cms"] ** 2 * c["L_cm"] / math.sqrt(Re),
                                rel_tol=1e-12), name
            late = [d for t, d in zip(s["t0"], s["drag"]) if t >= 0.5]
            assert late and min(late) > 0, (name, late)
        else:
            assert c["kind"] == "prescribed wave", name
            assert s["tracking_rms_cm"] < 0.01 * c["amp_L"] * c["L_cm"], (name, s["tracking_rms_cm"])
            xy = np.asarray(s["com_xy"])
            assert xy.shape == (len(s["com_t"]), 2) and np.all(np.isfinite(xy)), name
            if "envelope_from" in c:
                # the envelope it swam with is the named stored run's, as lampreyib.analysis
                # measures it now, times the stated scale; its tail entry is the record's amp_L
                from lampreyib.analysis import envelope

                es, eA = envelope(os.path.join(os.path.dirname(FIGURES), _hydro._source(c, "envelope_from")))
                assert np.allclose(c["envelope_s"], es, rtol=0, atol=1e-12), name
                assert np.allclose(c["envelope_half_L"], c["envelope_scale"] * 0.5 * eA, rtol=1e-12, atol=0), name
                assert c["amp_L"] == c["envelope_half_L"][-1], name
            if "shape_from" in c:
                # the recorded shape it swam with: the named stored run's frames, from t = 0, and
                # the record's amp_L is half that run's tail-beat amplitude
                from lampreyib.analysis import envelope
                from lampreyib.store import Run

                src = os.path.join(os.path.dirname(FIGURES), _hydro._source(c, "shape_from"))
                t = np.asarray(Run(src)["nodes"]["t"])
                assert c["shape_frames"] == t.size and t[0] == 0.0 and c["T_s"] <= t[-1] + 1e-9, name
                assert c["amp_L"] == pytest.approx(0.5 * envelope(src)[1][-1], rel=1e-12), name
            if "shape_nodes_from" in c:
                # every node's recorded motion: the named file's frames, from t = 0, of the wide body's nodes
                from lampreyib.body import BodyConfig, build_body

                with np.load(os.path.join(os.path.dirname(FIGURES), c["shape_nodes_from"])) as d:
                    t, X, X0 = d["t"], d["X"], d["X0"]
                b = build_body(BodyConfig(width_profile="wide")).X0
                assert X.shape == (t.size, b.shape[0], 2) and c["shape_frames"] == t.size and t[0] == 0.0, name
                assert np.allclose(X0 - X0.mean(0), b - b.mean(0), rtol=0, atol=1e-9), name


def test_wave_measures_do_not_depend_on_the_weak_crest_guard():
    """The book says the wavelength and wave speed stop moving once weak crests are kept: on the
    committed stiff and σ runs of the study's first earlier set (figures/data/nobend, among the
    sets the book's table reads), going from the default
    fraction 0.05 to 0.02 of the largest |κ| moves neither by more than 1 % (measured: not at
    all on these 16 runs), while the first releases' 0.2 moves the wave speed of every one of
    them by more than 5 % (measured: 8–34 %)."""
    import _wave
    from lampreyib import kinematics as kin

    items = _wave.stored_runs(roots=("nobend",))
    if not items:
        pytest.skip("no stored stiff or σ runs in figures/data/nobend")
    far = 0
    for _, c, d in items:
        t, X, L, w0, w1 = _wave.wave_input(d)
        lam, cw = kin.body_wave(t, X, L, w0, w1)
        lam2, cw2 = kin.body_wave(t, X, L, w0, w1, min_rel=0.02)
        assert lam2 == pytest.approx(lam, rel=0.01), c
        assert cw2 == pytest.approx(cw, rel=0.01), c
        far += abs(kin.body_wave(t, X, L, w0, w1, min_rel=0.2)[1] / cw - 1) > 0.05
    assert far == len(items)


def test_spine_frame_is_a_full_run_of_the_finer_grid():
    """The stored frame that the book uses to show the spine's crumple comes from a full run of
    the finer-grid sweep (every spine node, the two sides), and shows what the book says: the
    spine turns by more than 1 rad somewhere from one node to the next, the centreline between
    the sides nowhere by more than 0.5 rad, both stay within a cell of each other, and the
    spine's links keep their length to within 5 %."""
    import json

    import _wave

    if not os.path.exists(_wave.SPINE_FRAME):
        pytest.skip(f"no {_wave.SPINE_FRAME}")
    sp = _wave.spine()
    prov = json.loads(str(np.load(_wave.SPINE_FRAME)["provenance"]))
    cfg = _flat(prov["config"])
    ref = _flat(_sweep137.sweep_config())
    assert {k for k in set(cfg) | set(ref) if cfg.get(k) != ref.get(k)} <= {("code",)}
    assert sp["midline"].size == 2 * sp["left"].size - 1 == 2 * sp["right"].size - 1
    cur = sp["curves"]
    assert cur["spine (all nodes)"]["turn_max"] > 1.0
    assert cur["centreline between the sides"]["turn_max"] < 0.5
    X = sp["X"]
    C = 0.5 * (X[sp["left"]] + X[sp["right"]])
    assert np.max(np.hypot(*(X[sp["midline"][::2]] - C).T)) < sp["h_cm"]
    # the crumple keeps the spine's links near their length (measured: −2.9 … +2.1 %)
    lo, _, hi = _wave.link_strains()["midline"]
    assert -0.05 < lo and hi < 0.05


def test_crumple_record_is_what_the_book_says():
    """The short runs of dev/swimming/crumple.py (figures/data/sweep137/crumple.json), as the
    Energetics chapter describes them: each carries its provenance and a spine series to 0.5 s;
    the spine stays straight until about 0.3 s
    and crumples by 0.5 s in the base run; half the time step and the regulariser off give the
    same crumple (within 10 %); without muscle force, and on the study's grid, the spine stays
    smooth (below a tenth of the base run's rms), and so it does when the spine resists bending
    at the node scale (numerics.spine_bending_c = 0.002 and 0.01)."""
    path = os.path.join(_sweep137.ROOT, "crumple.json")
    if not os.path.exists(path):
        pytest.skip(f"no {path}")
    rec = _common.read_json(path)
    v = rec["variants"]
    assert set(v) == {"base", "dt/2", "passive", "c = 0", "L/68", "bend 0.002", "bend 0.01"}
    for name, e in v.items():
        assert e["provenance"].get("git_commit") and e["provenance"].get("wall_s", 0) > 0, name
        assert len(e["t"]) == len(e["turn_rms"]) == len(e["turn_max"]) and e["t"][-1] == pytest.approx(0.5), name
    at = lambda k, tq: float(np.interp(tq, v[k]["t"], v[k]["turn_rms"]))  # noqa: E731
    base = at("base", 0.5)
    assert at("base", 0.2) < 1e-3 < 0.05 < base
    assert at("dt/2", 0.5) == pytest.approx(base, rel=0.1)
    assert at("c = 0", 0.5) == pytest.approx(base, rel=0.1)
    assert max(v["passive"]["turn_rms"]) < 0.1 * base
    assert at("L/68", 0.5) < 0.1 * base
    for k in ("bend 0.002", "bend 0.01"):
        assert max(v[k]["turn_rms"]) < 0.1 * base, k


def test_finer_grid_variants_change_one_entry_each():
    """figures/data/spine137c holds VLWσ on L/137 with the bending with one entry of the
    configuration changed (figures/_sweep137.VARIANTS): each stored run must have exactly the
    configuration dev/swimming/sweep_nx1024_cbs.json with that entry (Fmax as the stated multiple
    of the default), and equal to its own dev/swimming configuration file; it carries provenance."""
    from lampreyib.activation import default_fmax
    from lampreyib.body import BodyConfig, build_body
    from lampreyib.store import Run

    root = _sweep137.VARIANT_ROOT
    if not os.path.isdir(root):
        pytest.skip(f"no {root}")
    base = _flat(_common.read_json(_sweep137.BEND_CONFIG))
    seen = 0
    for name, _, cfg_file, key, value in _sweep137.VARIANTS:
        d = os.path.join(root, name)
        if not os.path.exists(os.path.join(d, "run.h5")):
            continue
        seen += 1
        r = Run(d)
        got = _flat(r.config)
        want = dict(base)
        want[key] = value * default_fmax(build_body(BodyConfig(width_profile="wide"))) if key == ("activation", "Fmax") else value
        assert set(got) == set(want), name
        for k in want:
            assert got[k] == want[k] or (isinstance(want[k], float) and math.isclose(got[k], want[k], rel_tol=1e-12)), \
                (name, k, got[k], want[k])
        cfg = os.path.join(os.path.dirname(FIGURES), "dev", "swimming", cfg_file)
        assert _flat(_common.read_json(cfg)) == got, name
        assert r.provenance.get("git_commit") and r.provenance.get("wall_s", 0) > 0, name
    assert seen, f"{root} holds none of the variants"


def test_envelope_of_a_stored_run_ends_at_its_tail_amplitude():
    """lampreyib.analysis.envelope over analyze's window, about the same width-weighted centre of
    mass and swimming direction: its tail entry is analyze's A_L (to round-off), its arclength
    fractions run from 0 to 1, and every entry is a positive excursion of less than half a body
    length (what the Body chapter's envelope figure draws)."""
    from lampreyib.analysis import analyze, envelope

    d = os.path.join(FIGURES, "data", "spine137", "VLWs")
    if not os.path.exists(os.path.join(d, "run.h5")):
        pytest.skip(f"no stored run at {d}")
    s, A = envelope(d)
    assert s[0] == 0 and s[-1] == pytest.approx(1.0, abs=1e-15) and np.all(np.diff(s) > 0)
    assert A[-1] == pytest.approx(analyze(d)["A_L"], rel=1e-12)
    assert np.all((A > 0) & (A < 0.5))


def test_forcefield_record_is_its_vorticity():
    """The Body chapter's comparison of the muscle-driven VLWσ (c = 0.003, L/137) with the tethered
    body that follows its nodes (dev/swimming/forcefield.py): the stored vorticity about each body
    at three instants gives, recomputed here, the record's enstrophy inside the body's outline and
    within 3 h of it, whole and at the grid scale, for both runs (to 1e-9); and both bodies are
    free: the net force of every force the record sums is small next to its rms nodal force."""
    rec, crops = _hydro.forcefield()
    assert rec is not None and crops is not None, f"no record under {_hydro.FORCEFIELD}"
    dev = os.path.join(os.path.dirname(FIGURES), "dev", "swimming")
    if dev not in sys.path:
        sys.path.insert(0, dev)
    import forcefield as ff

    from lampreyib.fluid import Grid

    res = rec["result"]
    en = res["enstrophy"]
    h = float(crops["h"])
    left, right = crops["left"], crops["right"]
    assert len(crops["t"]) >= 3
    for k, t in enumerate(crops["t"]):
        i = int(np.argmin(np.abs(np.asarray(en["t"]) - t)))
        assert abs(en["t"][i] - t) < 1e-9, t
        for who in ("swimmer", "tethered"):
            w = np.asarray(crops[who][k], float)
            ox, oy = crops[who + "_origin"][k]
            g = Grid(w.shape[1], w.shape[0], h, origin=(ox, oy))
            X = np.asarray(crops[who + "_X"][k], float)
            mi, mn = ff.regions(X, left, right, g)
            # the crop's edges lie far outside both regions, so its (1 2 1) average there is the domain's
            assert not (mi | mn)[[0, -1], :].any() and not (mi | mn)[:, [0, -1]].any()
            e = w ** 2 * h * h
            eg = (w - ff.smooth121(w)) ** 2 * h * h
            # (both runs stored their vorticity as float32, as the crops do: the sums differ in order only)
            want, want_g = en["per_frame"][who][i], en["per_frame"][who + "_grid_scale"][i]
            assert e[mi].sum() == pytest.approx(want[0], rel=1e-9) and e[mn].sum() == pytest.approx(want[1], rel=1e-9)
            assert eg[mi].sum() == pytest.approx(want_g[0], rel=1e-9) and eg[mn].sum() == pytest.approx(want_g[1], rel=1e-9)
    for name, s in res["mean_over_frames"].items():
        if s["rms_node_force"] > 0 and name in ("total", "tethered", "tethered, one step"):
            assert s["max_abs_net_force"] < 1e-6 * s["rms_node_force"] * 1283, (name, s)


def test_filament_records_keep_the_torque_where_they_say():
    """The filament-smoothing records of the Results chapter (figures/_filament.py):
    - dev/swimming/filament_ends.py's variants: each 0.5-s speed is its own centre-of-mass series'
      (to 1e-12); the two variants that keep the torque gave the fluid no torque beyond the nodes'
      (rms below 1e-9 of the leaking variants'), the two that do not gave it some; the first
      version's variant (one-sided ends, torque leaked) starts like the stored 6-s run of the
      first version (62f0b69), and the exact one like the stored 10-s run with the filter on
      main, over the first second (to 1e-3 L/s: the same arithmetic, other FFT plans);
    - the stored runs with the smoothing carry it in their configuration, and the first
      version's runs name its commit."""
    from lampreyib.store import Run

    import _filament

    if not os.path.exists(_filament.ENDS):
        pytest.skip(f"no {_filament.ENDS}")
    rec = _common.read_json(_filament.ENDS)["variants"]
    L = 4 * math.pi
    gap = {}
    for v, r in rec.items():
        t, com = np.asarray(r["t"]), np.asarray(r["com"])
        for a, u in zip(r["U_Ls_t0"], r["U_Ls"]):
            p0 = np.array([np.interp(a, t, com[:, j]) for j in range(2)])
            p1 = np.array([np.interp(a + 0.5, t, com[:, j]) for j in range(2)])
            assert math.isclose(u, np.hypot(*(p1 - p0)) / 0.5 / L, rel_tol=1e-12), v
        assert r["config"]["numerics"]["filament_smooth_h"] > 0 and r["provenance"]["git_commit"], v
        gap[v] = r["torque_gap_rms"]
    kept = [gap[v] for v in ("exact", "cut") if v in gap]
    leaked = [gap[v] for v in ("leak", "cut_leak") if v in gap]
    if kept and leaked:
        assert max(kept) < 1e-9 * min(leaked), gap
    assert all(g > 0 for g in leaked), gap

    def first_second(run_dir):
        r = Run(run_dir)
        e = r["energy"]
        t, com = np.asarray(e["t"]), np.asarray(e["com"])
        return [np.hypot(*(np.array([np.interp(a + 0.5, t, com[:, j]) for j in range(2)])
                           - np.array([np.interp(a, t, com[:, j]) for j in range(2)]))) / 0.5 / L for a in (0.0, 0.5)]

    for v, d in (("cut_leak", os.path.join(_filament.SIGMA_ROOT, "VLWs_nx512_fs0.5_62f0b69")),
                 ("exact", os.path.join(_filament.ROOT, "VLWs"))):
        if v in rec and os.path.exists(os.path.join(d, "run.h5")):
            assert np.allclose(rec[v]["U_Ls"][:2], first_second(d), atol=1e-3), (v, rec[v]["U_Ls"][:2], first_second(d))
    for d in _filament.runs().values():
        assert Run(d).config["numerics"]["filament_smooth_h"] == 0.5, d
    for name in os.listdir(_filament.SIGMA_ROOT) if os.path.isdir(_filament.SIGMA_ROOT) else []:
        if name.endswith("_62f0b69"):
            assert Run(os.path.join(_filament.SIGMA_ROOT, name)).provenance["git_commit"].startswith("62f0b69"), name


def test_ensemble_medians_and_the_paper_rows_come_from_the_members():
    """figures/_ensemble.medians is each code's median over its members, metric by metric;
    with_identical gives 000σ and 0000 the members of 000S (one swimmer, see
    test_swimmers_without_v_l_w_do_not_depend_on_the_spring); paper_rows's lead of 000S over
    VLWσ at 6 s is the median over every pair of members of the difference of their distances
    from the start, and agrees in sign count with _ensemble.lead; its other rows are
    lampreyib.reproduction.table of the medians."""
    import _ensemble
    from lampreyib.reproduction import table

    res = _ensemble.member_results(codes=("000S", "VLWσ"))
    if set(res) != {"000S", "VLWσ"}:
        pytest.skip("no ensembles of 000S and VLWσ")
    med = _ensemble.medians(res)
    for c, rows in res.items():
        assert med[c]["n"] == len(rows) >= 4
        for m in ("U_Ls", "CoT", "phase_lag", "wavelength_L"):
            assert med[c][m] == np.median([r[m] for r in rows]), (c, m)
    both = _ensemble.with_identical(res)
    assert both["000σ"] is res["000S"] and both["0000"] is res["000S"] and "VLWσ" in both
    d = _ensemble.lead_distances(res)
    ahead, pairs = _ensemble.lead(res)
    assert d.size == pairs == len(res["000S"]) * len(res["VLWσ"]) and int((d > 0).sum()) == ahead
    rows = {r["key"]: r for r in _ensemble.paper_rows(res)}
    assert rows["lead_6s"]["ours"] == pytest.approx(float(np.median(d)), rel=1e-15)
    want = {r["key"]: r for r in table(results=med, given={"lead_6s": (0.0, "")})}
    for k in ("U_000S", "U_VLWs", "CoT_all"):
        assert rows[k]["ours"] == pytest.approx(want[k]["ours"], rel=1e-15), k
    assert rows["CoT_all"]["ours"] == pytest.approx(med["000S"]["CoT"] / med["VLWσ"]["CoT"], rel=1e-12)


def test_ensemble_members_start_alike_and_come_apart():
    """The ensemble (figures/data/ensemble, figures/_ensemble.py) samples one swimmer: each member
    has the study's configuration of its code (figures/data/paper) but for the perturbation,
    1e-9 h with its own seed; over the first second every member swims at its code's speed in the
    study's run to 1e-3 L/s (a billionth of a cell changes nothing yet, and nor do the other
    solver and CPU of the study's run); and by the end each member's centre of mass is at least
    1e-3 L from the first member's, some 10⁸ times the displacement at t = 0, the distance having
    grown exponentially, and the members' speeds over 6–10 s spread over more than a tenth of
    their mean (the chaos has made them separate samples). How far apart the members end up
    depends on the code: a code that barely moves covers less than 0.1 L in the 10 s."""
    from lampreyib.analysis import analyze
    from lampreyib.reproduction import interval_speeds
    from lampreyib.store import Run

    import _ensemble

    ms = _ensemble.members()
    if not ms:
        pytest.skip(f"no {_ensemble.ROOT}")
    dflt = _flat(SwimmerConfig().to_dict())
    for code, members in ms.items():
        study = _common.run_dir(code, os.path.join(DATA, "paper"))
        ref = Run(study)
        b = _flat(ref.config)
        u_ref = interval_speeds(ref, every=1.0)[1][0] / ref.metadata["length"]
        seeds = [s for s, _ in members]
        assert len(set(seeds)) == len(seeds) >= 2, code
        for seed, d in members:
            r = Run(d)
            a = _flat(r.config)
            changed = {k for k in set(a) | set(b) if a.get(k, dflt.get(k)) != b.get(k, dflt.get(k))}
            assert changed == {("numerics", "perturb_nodes_h"), ("numerics", "perturb_seed")}, (d, changed)
            assert a[("numerics", "perturb_nodes_h")] == 1e-9 and a[("numerics", "perturb_seed")] == seed, d
            assert r.provenance.get("git_commit") and r.provenance.get("wall_s"), d
            u = interval_speeds(r, every=1.0)[1][0] / r.metadata["length"]
            assert abs(u - u_ref) < 1e-3, (d, u, u_ref)
        for seed, t_small, t_large, rate in _ensemble.apart_times(code):
            assert np.isfinite(t_small) and rate > 0, (code, seed, t_small, rate)
        u = np.array([analyze(d)["U_Ls"] for _, d in members])
        assert np.ptp(u) > 0.1 * u.mean(), (code, u)

"""The ensembles of the paper's named swimmers, read for the book's Results chapter.

The runs (``figures/data/ensemble/CODE_pK``, σ written s; each from a clean clone, its commit in
its provenance; made by ``bash dev/swimming/ensemble.sh OUT 8 1e-9 VLWs 000S``, then ``VL00 VLW0`` and ``VLWS 0LWs``
(the codes of the paper's other comparisons between two swimmers) and compacted by
``python dev/swimming/compact_study.py --out figures/data/ensemble --name "{code}_p{seed}" RUN …``):
the paper profile (512 × 216 cells, Δt = 1e-4 s, 10 s) with only ``numerics.perturb_nodes_h`` =
1e-9 and ``numerics.perturb_seed`` = K added, K = 1, 2, …: every node displaced at t = 0 by a
Gaussian of a billionth of a cell, a different one for each member. The runs are chaotic, so
that difference grows until the members are independent samples of the same swimmer; the
ensemble measures what one run of the study (``figures/data/paper``) is a sample of.

``python figures/_ensemble.py`` prints the tables.
"""
import os
import re
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if os.path.dirname(HERE) not in sys.path:
    sys.path.insert(0, os.path.dirname(HERE))

DATA = os.path.join(HERE, "data")
ROOT = os.path.join(DATA, "ensemble")
#: (metric of lampreyib.analysis.analyze, column label)
METRICS = (("U_Ls", "U (L/s)"), ("A_L", "A_L (L, peak to peak)"), ("St", "St"),
           ("wavelength_L", "λ (L)"), ("wave_speed_Ls", "wave speed (L/s)"), ("phase_lag", "phase lag"),
           ("CoT", "CoT (mJ cm⁻¹ g⁻¹)"), ("CP", "C_P"))
#: how the paper's value is found: the key of lampreyib.reproduction.PAPER for the code (U of the
#: two named swimmers), else for the code's spring group ("stiff": a stiff or calcium-dependent
#: series spring; "soft"), with {g} standing for the group; None: the paper gives none
PAPER_KEYS = {"U_Ls": {"VLWσ": "U_VLWs", "000S": "U_000S", None: "U_{g}"}, "A_L": "A2_{g}", "St": "St_{g}",
              "wavelength_L": "lam_{g}", "wave_speed_Ls": "c_{g}", "phase_lag": "lag_{g}"}
#: ensembles of the same swimmers with another time step (figures/data/ensemble_dt5e-05: the same
#: configuration with numerics.dt = 5e-5 s, made with SET="numerics.dt=5e-5")
DT_ROOTS = (os.path.join(DATA, "ensemble_dt5e-05"),)
#: the codes of the paper's named swimmers and its other comparisons between two swimmers, with
#: eight members each (four for 0LW0); the other 17 codes have four members each
NAMED = ("VLWσ", "000S", "VL00", "VLW0", "VLWS", "0LWσ", "0LW0")
#: separations of a member's centre of mass from member 1's at which the members count as
#: apart (cm): a thousandth and a tenth of the body length
APART_L = (1e-3, 0.1)


def members(root=ROOT):
    """{code: [(seed, run folder)]} of the stored members, by seed."""
    from lampreyib.codes import parse_code

    out = {}
    if not os.path.isdir(root):
        return out
    for name in sorted(os.listdir(root)):
        m = re.fullmatch(r"(.+)_p(\d+)", name)
        if m and os.path.exists(os.path.join(root, name, "run.h5")):
            out.setdefault(parse_code(m.group(1)).name, []).append((int(m.group(2)), os.path.join(root, name)))
    return {c: sorted(v) for c, v in out.items()}


def paper_value(metric, code):
    """The paper's value for `metric` of `code` (A as half the peak-to-peak excursion, so
    compared with A_L/2: returned ×2 here to stand beside our A_L), or None. Codes with the soft
    series spring (``…0``) take the paper's soft-spring values, the others its stiff-spring ones."""
    from lampreyib.codes import SPRING_SOFT, parse_code
    from lampreyib.reproduction import PAPER

    key = PAPER_KEYS.get(metric)
    if isinstance(key, dict):
        key = key.get(code, key.get(None))
    if key is None:
        return None
    key = key.format(g="soft" if parse_code(code).spring == SPRING_SOFT else "stiff")
    row = next((r for r in PAPER if r["key"] == key), None)
    if row is None:
        return None
    return 2.0 * row["paper"] if row.get("amplitude") == "half" else row["paper"]


def member_results(root=ROOT, codes=None):
    """{code: [dict]} for every stored member (of ``codes`` only, if given): seed, path, the
    analysis over 6–10 s (lampreyib.analysis.analyze), ``turn`` (the largest turn, degrees),
    ``speeds`` (U over each whole second, L/s) and ``wall_s`` (from the provenance)."""
    from lampreyib.analysis import analyze
    from lampreyib.reproduction import interval_speeds, largest_turn
    from lampreyib.store import Run

    out = {}
    for code, ms in members(root).items():
        if codes is not None and code not in codes:
            continue
        rows = []
        for seed, path in ms:
            run = Run(path)
            _, v = interval_speeds(run, every=1.0)
            rows.append({"seed": seed, "path": path, **analyze(path), "turn": largest_turn(run),
                         "speeds": v / run.metadata["length"],
                         "wall_s": float(run.provenance.get("wall_s", np.nan))})
        out[code] = rows
    return out


#: codes that are one swimmer with another under the model's equations (with V, L and W off
#: the force does not depend on the series spring; the study's runs of the three agree to the
#: bit, tests/test_figure_data.py), so their ensembles are not run again: they are the other's
IDENTICAL = {"000σ": "000S", "0000": "000S"}


def with_identical(results):
    """``results`` with the codes of :data:`IDENTICAL` that have no members of their own given
    their twin's members (the same list of dicts)."""
    out = dict(results)
    for code, twin in IDENTICAL.items():
        if code not in out and twin in out:
            out[code] = out[twin]
    return out


def summary(results):
    """{code: {metric: {mean, sd, median, min, max, n}}} over the members (sd with n − 1)."""
    out = {}
    for code, rows in results.items():
        out[code] = {}
        for m, _ in METRICS + (("turn", ""),):
            x = np.array([r[m] for r in rows], dtype=float)
            out[code][m] = {"mean": float(x.mean()), "sd": float(x.std(ddof=1)) if x.size > 1 else float("nan"),
                            "median": float(np.median(x)), "min": float(x.min()), "max": float(x.max()),
                            "n": int(x.size)}
    return out


def apart_times(code, root=ROOT):
    """For each member after the first: the first times (s) at which its centre of mass is
    APART_L[0] L and APART_L[1] L from member 1's (lampreyib.reproduction.separation; NaN if
    never), and the exponential growth rate of that separation between 1e-8 and 1e-3 L (1/s;
    lampreyib.reproduction.growth_rate). Returns [(seed, t_small, t_large, rate)]."""
    from lampreyib.reproduction import growth_rate, separation
    from lampreyib.store import Run

    ms = members(root).get(code, [])
    if len(ms) < 2:
        return []
    first = Run(ms[0][1])
    L = float(first.metadata["length"])
    out = []
    for seed, path in ms[1:]:
        t, d = separation(first, Run(path))
        d = d / L
        ts = [float(t[np.argmax(d >= a)]) if (d >= a).any() else float("nan") for a in APART_L]
        rate, _ = growth_rate(t, d, lo=1e-8, hi=1e-3)
        out.append((seed, ts[0], ts[1], float("nan") if rate is None else rate))
    return out


def study_percentile(results, code, study_root=os.path.join(DATA, "paper")):
    """(the study's run's U over 6–10 s, the fraction of the members slower than it), or None
    when the study's run of `code` is not stored."""
    from lampreyib.analysis import analyze
    from lampreyib.store import code_dir

    d = code_dir(code, study_root)
    if code not in results or not os.path.exists(os.path.join(d, "run.h5")):
        return None
    u = analyze(d)["U_Ls"]
    return u, float(np.mean([r["U_Ls"] < u for r in results[code]]))


def pair_ratio(results, a, b, metric):
    """metric(a) / metric(b) over the members: {mean, median: the ratio of the members' means and
    of their medians; min, max: its range over all pairs of members}, or None without both
    codes. C_P goes as U⁻³, so its mean is held by the slowest members and the ratio of the
    medians says more."""
    if a not in results or b not in results:
        return None
    ca = np.array([r[metric] for r in results[a]])
    cb = np.array([r[metric] for r in results[b]])
    pairs = ca[:, None] / cb[None, :]
    return {"mean": float(ca.mean() / cb.mean()), "median": float(np.median(ca) / np.median(cb)),
            "min": float(pairs.min()), "max": float(pairs.max())}


#: how a metric is written in the ratios' table
RATIO_LABELS = {"CoT": "CoT", "CP": "C_P", "P_erg_s": "P"}


def paper_ratios(results):
    """The paper's ratio claims (lampreyib.reproduction.PAPER, kinds "ratio", "pairs_V" and
    "pairs_sigma") for every pair of codes that both have members here: [{key, wording, a, b,
    metric, mean, median, min, max, paper}], mean/median the ratio of the members' means/medians
    and min/max its range over all pairs of members (pair_ratio). A claim on C_P (the power over
    ½ρcU³) comes with a second row for the metabolic power P itself (``P_erg_s``): the paper's
    wording ("reduces the power") reads either way, and C_P's U⁻³ makes it huge for a swimmer
    that barely moves."""
    from lampreyib.reproduction import PAPER, claim_pairs

    out = []
    for p in PAPER:
        metrics = (p["metric"], "P_erg_s") if p.get("metric") == "CP" else (p.get("metric"),)
        for (a, b), metric in ((ab, m) for ab in claim_pairs(p) for m in metrics):
            r = pair_ratio(results, a, b, metric)
            if r is not None:
                paper = p.get("paper_text") or (f"{p['paper'][0]:g}–{p['paper'][1]:g}" if isinstance(p["paper"], tuple)
                                                else f"{p['paper']:g}")
                out.append({"key": p["key"], "wording": p["wording"], "section": p.get("section"), "a": a, "b": b,
                            "metric": metric, "label": RATIO_LABELS.get(metric, metric), **r, "paper": paper})
    return out


def distance_at(path, at):
    """How far (cm) the centre of mass of a stored run is from where it started, at t = `at`."""
    from lampreyib.store import Run

    e = Run(path)["energy"]
    t, com = np.asarray(e["t"]), np.asarray(e["com"])
    p = np.array([np.interp(at, t, com[:, j]) for j in range(2)])
    return float(np.hypot(*(p - com[0])))


def lead(results, a="000S", b="VLWσ", at=6.0):
    """How often a member of `a` has swum farther from its start than a member of `b` by
    t = `at` (the paper: 000S pulls ahead of VLWσ by 6 s): (pairs where a is ahead, all pairs),
    or None without both codes."""
    if a not in results or b not in results:
        return None
    d = lead_distances(results, a, b, at)
    return int((d > 0).sum()), int(d.size)


def lead_distances(results, a="000S", b="VLWσ", at=6.0):
    """(distance of a member of `a` from its start) − (that of a member of `b`) at t = `at`, in L,
    for every pair of members (an array; empty without both codes)."""
    from lampreyib.store import Run

    if a not in results or b not in results:
        return np.array([])
    L = float(Run(results[a][0]["path"]).metadata["length"])
    da = np.array([distance_at(r["path"], at) for r in results[a]])
    db = np.array([distance_at(r["path"], at) for r in results[b]])
    return ((da[:, None] - db[None, :]) / L).ravel()


def medians(results):
    """{code: {metric: the median over the members}} for every numeric entry of the members'
    analyses, with ``n`` (the number of members) and ``code``: one run's worth of numbers per
    code, for the tables and figures that take one run per code."""
    out = {}
    for code, rows in results.items():
        keys = [k for k, v in rows[0].items()
                if isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)]
        med = {k: float(np.median([r[k] for r in rows])) for k in keys}
        out[code] = {**med, "n": len(rows), "code": code}
    return out


def paper_rows(results, at=6.0):
    """lampreyib.reproduction.table of the paper's numbers against the members' medians
    (:func:`medians`), with the lead of 000S over VLWσ at 6 s as the median over every pair of
    their members (:func:`lead_distances`)."""
    from lampreyib.reproduction import table

    given = {}
    d = lead_distances(results, at=at)
    if d.size:
        given["lead_6s"] = (float(np.median(d)), f"median over {d.size} pairs of members; 000S ahead in "
                                                 f"{int((d > 0).sum())} of them")
    else:
        given["lead_6s"] = (None, "no members of 000S and VLWσ")
    return table(results=medians(results), given=given)


def compare_sets(res_a, res_b, metric="U_Ls"):
    """Two ensembles of one code (e.g. two time steps): the members' means and standard
    deviations of `metric`, the difference of the means with its standard error, and Welch's
    two-sided p-value (scipy.stats.ttest_ind, unequal variances)."""
    from scipy.stats import ttest_ind

    x = np.array([r[metric] for r in res_a], dtype=float)
    y = np.array([r[metric] for r in res_b], dtype=float)
    se = float(np.sqrt(x.var(ddof=1) / x.size + y.var(ddof=1) / y.size))
    return {"mean_a": float(x.mean()), "sd_a": float(x.std(ddof=1)), "n_a": int(x.size),
            "mean_b": float(y.mean()), "sd_b": float(y.std(ddof=1)), "n_b": int(y.size),
            "diff": float(x.mean() - y.mean()), "se": se,
            "p": float(ttest_ind(x, y, equal_var=False).pvalue)}


def make_figure(results, study=None):
    """U over each second of every member (thin lines), the study's run (black, dashed) where
    given ({code: speeds per second}), and the paper's U over 6–10 s (a bar), one panel per code."""
    import matplotlib.pyplot as plt

    codes = list(results)
    ncol = min(len(codes), 2)
    nrow = -(-len(codes) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.4 * nrow), sharey=True, squeeze=False,
                             constrained_layout=True)
    for ax in axes.flat[len(codes):]:
        ax.set_visible(False)
    axes = axes.flat[:len(codes)]
    for ax, code in zip(axes, codes):
        for r in results[code]:
            t = np.arange(r["speeds"].size) + 0.5
            ax.plot(t, r["speeds"], lw=1, alpha=0.8, label=f"member {r['seed']}")
        if study and code in study:
            s = study[code]
            ax.plot(np.arange(s.size) + 0.5, s, "k--", lw=1.5, label="the study's run")
        p = paper_value("U_Ls", code)
        if p is not None:
            ax.hlines(p, 6, 10, color="r", lw=3, alpha=0.6, label="the paper, 6–10 s")
        ax.set_title(f"{code}: {len(results[code])} members")
        ax.set_xlabel("t (s), middle of each 1-s interval")
        ax.grid(alpha=0.3)
    for ax in axes[::ncol]:
        ax.set_ylabel("U over the second (L/s)")
    axes[-1].legend(fontsize=7, ncol=2, loc="upper left")
    return fig


def _fmt(x, nd=3):
    return "—" if x is None or not np.isfinite(x) else f"{x:.{nd}g}"


def table_rows(results, summ):
    """Rows [metric label, code, mean ± sd, median, min – max, paper] of the summary."""
    rows = []
    for m, label in METRICS:
        for code in results:
            s = summ[code][m]
            rows.append([label, code, f"{_fmt(s['mean'])} ± {_fmt(s['sd'], 2)}", _fmt(s["median"]),
                         f"{_fmt(s['min'])} – {_fmt(s['max'])}", _fmt(paper_value(m, code))])
    return rows


def main():
    res = member_results()
    if not res:
        print(f"no members stored under {ROOT}")
        return
    summ = summary(res)
    for code, rows in res.items():
        print(f"{code}: {len(rows)} members")
        for r in rows:
            print(f"  p{r['seed']}: U {r['U_Ls']:.3f}  A_L {r['A_L']:.3f}  St {r['St']:.2f}  CoT {r['CoT']:.2f}  "
                  f"turn {r['turn']:.0f}°  wall {r['wall_s']:.0f} s  per second: "
                  + " ".join(f"{v:.3f}" for v in r["speeds"]))
        for seed, t1, t2, rate in apart_times(code):
            print(f"  p{seed} from p1: {APART_L[0]:g} L at {t1:.2f} s, {APART_L[1]:g} L at {t2:.2f} s, "
                  f"growth {rate:.2f}/s")
        sp = study_percentile(res, code)
        if sp:
            print(f"  the study's run: U {sp[0]:.3f}, faster than {100 * sp[1]:.0f} % of the members")
    for row in table_rows(res, summ):
        print(" | ".join(row))
    for q in paper_ratios(res):
        print(f"{q['label']}({q['a']})/{q['label']}({q['b']}): {q['mean']:.2f} from the means ({q['median']:.2f} from "
              f"the medians), {q['min']:.2f} … {q['max']:.2f} over the pairs; the paper: {q['paper']}")
    ld = lead(res)
    if ld:
        print(f"000S farther from its start than VLWσ at 6 s in {ld[0]} of {ld[1]} pairs of members")
    for root in DT_ROOTS:
        other = member_results(root)
        for code in other:
            if code in res:
                c = compare_sets(other[code], res[code])
                print(f"{code}, {os.path.basename(root)} against Δt = 1e-4 s: U {c['mean_a']:.3f} ± {c['sd_a']:.3f} "
                      f"(n = {c['n_a']}) against {c['mean_b']:.3f} ± {c['sd_b']:.3f} (n = {c['n_b']}); "
                      f"difference {c['diff']:+.3f} ± {c['se']:.3f}, Welch p = {c['p']:.2f}")


if __name__ == "__main__":
    main()

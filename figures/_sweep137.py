"""The study's codes on the finer grid (h = L/137), read for the book's Results chapter.

The runs: ``lampreyib sweep --profile paper --config dev/swimming/sweep_nx1024_cb.json`` (1024 × 432
cells, Δt = 4e-5 s, the lateral-spacing regulariser c = 1 and the link damping β = 2e-5 s of the
Body chapter, 10 s), stored compact in figures/data/sweep137/CODE. ``VLWσ`` was run with exactly
this configuration before the sweep began (the spacing study's two 10-s runs on L/137): its
second run, from the same kernels as the sweep's (``figures/data/spacing/VLWs_nx1024_c1_beta2e-05_10s_r2``),
stands for it here, and its first run is a replicate. ``python figures/_sweep137.py`` prints the
table beside the same codes on the study's grid (both sets).

The spine's node-scale bending (``numerics.spine_bending_c`` = 0.01, lampreyib.body.SpineBending):
the same configuration with that entry (dev/swimming/sweep_nx1024_cbs.json), for some codes, stored
compact in figures/data/spine137/CODE; :func:`bending_pairs` sets them beside the runs without it.
Further runs of some of them with scipy.fft instead of FFTW (round-off apart;
dev/swimming/sweep_nx1024_cbs_scipy.json) are in figures/data/spine137B/CODE; :func:`headline_sets`
gathers the paper's two named swimmers from every set with the bending. ``VLWσ`` with one entry
of that configuration changed (the bending's c, the muscles' Fmax) is in figures/data/spine137c
(:func:`variants137`).
"""
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if os.path.dirname(HERE) not in sys.path:
    sys.path.insert(0, os.path.dirname(HERE))

import _common  # noqa: E402

DATA = os.path.join(HERE, "data")
ROOT = os.path.join(DATA, "sweep137")
CONFIG = os.path.join(os.path.dirname(HERE), "dev", "swimming", "sweep_nx1024_cb.json")
#: VLWσ's runs with the sweep's configuration, made before the sweep (the first stands for the code)
VLWS_RUNS = [os.path.join(DATA, "spacing", "VLWs_nx1024_c1_beta2e-05_10s_r2"),
             os.path.join(DATA, "spacing", "VLWs_nx1024_c1_beta2e-05_10s")]
METRICS = ("U_Ls", "A_L", "St", "CoT", "CP")
BEND_ROOT = os.path.join(DATA, "spine137")
BEND_CONFIG = os.path.join(os.path.dirname(HERE), "dev", "swimming", "sweep_nx1024_cbs.json")
#: the measures compared with and without the spine's bending
BEND_METRICS = ("U_Ls", "A_L", "St", "CoT", "CP", "wavelength_L", "wave_speed_Ls", "phase_lag")


def runs(root=ROOT):
    """{code: run folder} of every finished run under ``root``; for the finer-grid set (the
    default root) VLWσ's run of the spacing study stands in where the sweep has none."""
    from lampreyib.reproduction import available, run_path

    out = {c: run_path(c, root) for c in available(root)}
    if root == ROOT and "VLWσ" not in out and os.path.exists(os.path.join(VLWS_RUNS[0], "run.h5")):
        out["VLWσ"] = VLWS_RUNS[0]
    from lampreyib.codes import ALL

    return {c: out[c] for c in ALL if c in out}


def analyze(root=ROOT):
    """({code: lampreyib.analysis.analyze() dict}, {code: run folder}) for the finer-grid set."""
    from lampreyib.analysis import analyze as _an

    rs = runs(root)
    return {c: _an(d) for c, d in rs.items()}, rs


def sweep_config(path=CONFIG):
    """The sweep's configuration file (dict); ``path=BEND_CONFIG`` for the runs with the spine's bending."""
    return _common.read_json(path)


#: the study's grid with the spine's bending: the study itself (figures/data/paper, the paper
#: profile), and further runs of some of its codes: 000S run before the bending's force was
#: written from differences of neighbours (round-off apart, the same configuration), and
#: replicates with scipy.fft
STUDY68 = os.path.join(DATA, "paper")
BEND68 = (os.path.join(DATA, "spine68"), os.path.join(DATA, "spine68B"))


def further68():
    """The further runs of the study's codes on its own grid with the spine's bending (besides the
    study's own run, figures/data/paper): {code: [(run folder, analyze() dict), ...]} from
    figures/data/spine68 then spine68B; empty where none are stored. The chapters set them beside
    the study's analyses they already hold."""
    from lampreyib.analysis import analyze as _an

    more = {}
    for root in BEND68:
        for c, d in runs(root).items():
            more.setdefault(c, []).append((d, _an(d)))
    return more


def u_spread(study, further):
    """{code: the largest over the smallest U of the code's runs}: the study's run (``study``,
    {code: analyze()}) and its further runs (``further``, as :func:`further68` returns), for the
    codes that have both."""
    return {c: max(u) / min(u) for c, fs in further.items() if c in study
            for u in [[study[c]["U_Ls"]] + [a["U_Ls"] for _, a in fs]]}


#: further runs on L/137 with the spine's bending: the same configuration with scipy.fft
#: (round-off apart), compact in figures/data/spine137B/CODE
BEND137B = os.path.join(DATA, "spine137B")
BEND137B_CONFIG = os.path.join(os.path.dirname(HERE), "dev", "swimming", "sweep_nx1024_cbs_scipy.json")
#: the two swimmers the paper names (§3.1: 000S at 0.51 L/s, VLWσ at 0.50 L/s)
HEADLINE = ("VLWσ", "000S")
#: the measures of their table: (analyze() key, heading, the entry of lampreyib.reproduction.PAPER
#: with the paper's value, "{code}" for the code's own, the rest the stiff and σ springs' group
#: value), A as half the peak-to-peak excursion (the paper's A, see reproduction.PAPER)
HEADLINE_METRICS = (("U_Ls", "U (L/s)", "U_{code}"), ("A_half", "A = A_L/2 (L)", "A2_stiff"),
                    ("St", "St", "St_stiff"), ("wavelength_L", "λ (L)", "lam_stiff"),
                    ("wave_speed_Ls", "wave speed (L/s)", "c_stiff"), ("phase_lag", "phase lag", "lag_stiff"),
                    ("CoT", "CoT (mJ cm⁻¹ g⁻¹)", None))


def headline_sets(study, second68, study_name="L/68, the study"):
    """The paper's two named swimmers (:data:`HEADLINE`) in every stored set with the spine's
    bending: [(name, {code: analyze() dict})] for the study (``study``) and its second runs
    (``second68``, figures/data/spine68B; both {code: analyze()}), the L/137 runs
    (figures/data/spine137) and their further runs (figures/data/spine137B). A set is listed
    when it holds at least one of the two codes."""
    from lampreyib.analysis import analyze as _an

    def pick(res):
        return {c: res[c] for c in HEADLINE if c in res}

    sets = [(study_name, pick(study)), ("L/68, second runs (scipy.fft)", pick(second68))]
    for root, name in ((BEND_ROOT, "L/137"), (BEND137B, "L/137, second runs (scipy.fft)")):
        sets.append((name, {c: _an(d) for c, d in runs(root).items() if c in HEADLINE}))
    return [(n, r) for n, r in sets if r]


def headline_table(sets, fmt):
    """(header, rows) of the table of the paper's two swimmers: for each code a row of the paper's
    values, then one per set of :func:`headline_sets` that holds it (``fmt``: number -> str)."""
    from lampreyib.codes import parse_code
    from lampreyib.reproduction import PAPER

    paper = {p["key"]: p for p in PAPER}
    header = ["swimmer", "run"] + [h for _, h, _ in HEADLINE_METRICS]
    rows = []
    for c in HEADLINE:
        key = lambda k: None if k is None else k.format(code=parse_code(c).path_name)  # noqa: E731
        rows.append([c, "the paper"] + [fmt(paper[key(k)]["paper"]) + ("" if k and "{code}" in k else " *")
                                        if k else "—" for _, _, k in HEADLINE_METRICS])
        for name, res in sets:
            if c in res:
                a = dict(res[c], A_half=res[c]["A_L"] / 2)
                rows.append([c, name] + [fmt(a[m]) for m, _, _ in HEADLINE_METRICS])
    return header, rows


def bending_pairs():
    """{code: (analyze() without, analyze() with the spine's bending)} for every code stored in
    figures/data/spine137, and {code: (folder, folder)}; "without" is the run of
    figures/data/sweep137, None where that code is not stored there (``000S``, which folds)."""
    from lampreyib.analysis import analyze as _an

    with_b, without = runs(BEND_ROOT), runs()
    return ({c: (_an(without[c]) if c in without else None, _an(d)) for c, d in with_b.items()},
            {c: (without.get(c), d) for c, d in with_b.items()})


#: VLWσ on L/137 with the bending, one entry of its configuration (BEND_CONFIG) changed at a time,
#: compact in figures/data/spine137c/NAME: (folder name, label, configuration in dev/swimming, the
#: entry changed, its value; Fmax as a multiple of the default, lampreyib.activation.default_fmax)
VARIANT_ROOT = os.path.join(DATA, "spine137c")
VARIANTS = (("VLWs_c0.003", "c = 0.003", "sweep_nx1024_cbs_c0.003.json", ("numerics", "spine_bending_c"), 0.003),
            ("VLWs_F4-3", "Fmax × 4/3", "sweep_nx1024_cbs_F4-3.json", ("activation", "Fmax"), 4 / 3))


def variants137():
    """VLWσ on L/137: [(label, analyze() dict, run folder)] without the spine's bending (the spacing
    study's run of the sweep's configuration), with it (c = 0.01, figures/data/spine137/VLWs), and
    each stored variant of :data:`VARIANTS` (figures/data/spine137c)."""
    from lampreyib.analysis import analyze as _an

    out = []
    for label, d in (("no bending (c = 0)", VLWS_RUNS[0]), ("c = 0.01 (the sweep's)", os.path.join(BEND_ROOT, "VLWs"))):
        if os.path.exists(os.path.join(d, "run.h5")):
            out.append((label, _an(d), d))
    for name, label, _, _, _ in VARIANTS:
        d = os.path.join(VARIANT_ROOT, name)
        if os.path.exists(os.path.join(d, "run.h5")):
            out.append((label + ", c = 0.01" if "Fmax" in label else label, _an(d), d))
    return out


def split_variants137(var):
    """From :func:`variants137`'s list: (the analyze() dict of the run with c = 0.01, or None
    where it is not stored; the entries of the stored :data:`VARIANTS`), told apart by folder."""
    norm = os.path.normpath
    ref = next((a for _, a, d in var if norm(d) == norm(os.path.join(BEND_ROOT, "VLWs"))), None)
    return ref, [v for v in var if norm(os.path.dirname(norm(v[2]))) == norm(VARIANT_ROOT)]


def missing_variants137():
    """[(label, configuration file in dev/swimming)] of the :data:`VARIANTS` with no stored run."""
    return [(label, cfg) for name, label, cfg, _, _ in VARIANTS
            if not os.path.exists(os.path.join(VARIANT_ROOT, name, "run.h5"))]


def ratio(res, a, b, metric):
    """res[a][metric] / res[b][metric], or None where either is missing."""
    if a in res and b in res:
        return float(res[a][metric] / res[b][metric])
    return None


def make_figure(res137, sets68, names68=("L/68, first set", "L/68, second set"), replicate137=None):
    """U and CoT per code: the finer grid against the study's grid (one or two sets).
    ``replicate137``: {code: analyze() dict} of further finer-grid runs (VLWσ's first run)."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    codes = list(res137)
    x = np.arange(len(codes))
    fig, axs = plt.subplots(1, 2, figsize=(9.5, 4.2), constrained_layout=True)
    for ax, (m, lab, log) in zip(axs, (("U_Ls", "U (L/s), 6–10 s", False), ("CoT", "CoT (mJ cm⁻¹ g⁻¹)", True))):
        for k, (res, nm, mk) in enumerate(zip(sets68, names68, ("o", "s"))):
            y = [res[c][m] if c in res else np.nan for c in codes]
            ax.plot(x - 0.3 + 0.15 * k, y, mk, mfc="none", color="0.4", ms=6, label=nm)
        ax.plot(x + 0.15, [res137[c][m] for c in codes], "D", color="C0", ms=6, label="L/137")
        if replicate137:
            y = [replicate137[c][m] if c in replicate137 else np.nan for c in codes]
            ax.plot(x + 0.3, y, "D", mfc="none", color="C0", ms=6, label="L/137, another run")
        if m == "U_Ls":
            ax.axhline(0.5, color="C3", lw=0.8, ls="--", label="the paper: ≈ 0.5 L/s (S, σ springs)")
            ax.set_ylim(0, max(0.6, 1.1 * np.nanmax(ax.get_ylim())))
        if log:
            ax.set_yscale("log")
            lo, hi = ax.get_ylim()
            ax.yaxis.set_major_locator(FixedLocator([v for v in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100) if lo <= v <= hi]))
            ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_xticks(x, codes)
        ax.set_xlim(-0.6, len(codes) - 0.4)
        ax.set_ylabel(lab)
        ax.grid(axis="y", lw=0.3)
    h, lab = axs[0].get_legend_handles_labels()
    fig.legend(h, lab, loc="outside lower center", ncols=len(lab), fontsize=7, frameon=False)
    fig.suptitle("The same codes on the study's grid (h = L/68) and on the finer grid (h = L/137)", fontsize=10)
    return fig


def main():
    from lampreyib.reproduction import analyze_all

    res137, rs = analyze()
    f68 = further68()
    b68more = {c: [a for _, a in fs] for c, fs in f68.items()}
    b68 = analyze_all(STUDY68, codes=sorted(f68))[0]
    sets = [analyze_all(os.path.join(DATA, d), codes=sorted(set(res137) | set(b68)))[0] for d in ("nobend", "nobendB")]
    print(f"{len(res137)} codes on L/137: {', '.join(res137)}")
    print(f"{'code':6s} " + " ".join(f"{m + ' 68a':>10s} {m + ' 68b':>10s} {m + ' 137':>10s}" for m in METRICS))
    for c, r in res137.items():
        print(f"{c:6s} " + " ".join(f"{sets[0].get(c, {}).get(m, np.nan):10.4g} {sets[1].get(c, {}).get(m, np.nan):10.4g} "
                                    f"{r[m]:10.4g}" for m in METRICS) + f"   {os.path.relpath(rs[c], HERE)}")
    pairs, dirs = bending_pairs()
    if pairs:
        print("\nwithout → with the spine's bending (c = 0.01), L/137:")
        print(f"{'code':6s} " + " ".join(f"{m:>22s}" for m in BEND_METRICS))
        for c, (a, b) in pairs.items():
            print(f"{c:6s} " + " ".join(f"{a[m] if a else np.nan:10.4g} → {b[m]:<9.4g}" for m in BEND_METRICS))
    var = variants137()
    if var:
        from _wave import spine_turning

        print("\nVLWσ on L/137, variants:")
        print(f"{'run':28s} " + " ".join(f"{m:>12s}" for m in BEND_METRICS) + f" {'turning':>8s}")
        for label, a, d in var:
            print(f"{label:28s} " + " ".join(f"{a[m]:12.4g}" for m in BEND_METRICS) + f" {spine_turning(d):8.4f}")
    if b68:
        print("\nthe study's grid with the spine's bending (the study, then its further runs) | the two sets without it:")
        for c, r in b68.items():
            print(f"{c:6s} " + "; ".join(
                f"{m} " + " ".join(f"{x[m]:.4g}" for x in [r] + b68more.get(c, []))
                + f" | {sets[0].get(c, {}).get(m, np.nan):.3g} {sets[1].get(c, {}).get(m, np.nan):.3g}" for m in BEND_METRICS))


if __name__ == "__main__":
    main()

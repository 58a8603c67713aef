"""Fig. 10: cost of transport and power coefficient of the 24 swimmers (paper §3.3).

(A) CoT (mJ cm⁻¹ g⁻¹) and (B) C_P = P / P_drag over the steady cycles, both with the
metabolic weighting ω = 0.2 of negative work, as computed by lampreyib.analysis.analyze.
The cells are laid out like the paper's code grid (Fig. 6): rows the velocity/length
dependence (00, 0L, V0, VL), columns the series spring (S stiff, σ calcium-dependent, 0 soft)
each without and with work-dependent deactivation (0, W). Each cell is coloured by its ratio
to the reference 000S on a logarithmic scale symmetric about 1 (blue: lower than 000S, red:
higher, like the paper) and annotated with its value; 000S has a dotted frame. Codes without a
stored run are hatched grey and labelled "no run". If 000S itself is missing, the colours are
relative to the geometric mean of the runs present and the title says so.

:func:`cot_table` gives the numbers (code → the dict of analyze: CoT, CP, U_Ls, A_L, St, ...)
for other pages and the tests. Reads the stored runs; about 0.3 s per run.
"""
import os

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.patches import Rectangle

import _common
from _common import plt
from lampreyib.analysis import analyze
from lampreyib.codes import ALL, parse_code
from lampreyib.errors import LampreyError

REFERENCE = "000S"
ROWS = ("00", "0L", "V0", "VL")                      # velocity, length dependence
COLS = tuple(w + sp for sp in "Sσ0" for w in "0W")   # (W, spring): 0S WS 0σ Wσ 00 W0
RATIO_TICKS = (1e-4, 1e-3, 1e-2, 1 / 30, 1 / 10, 1 / 6, 1 / 4, 1 / 3, 1 / 2, 2 / 3, 0.8, 0.9, 1, 1.1, 1.25, 1.5, 2, 3,
               4, 6, 10, 30, 100, 1e3, 1e4)
_CACHE = {}


def code_at(row, col):
    """The code of cell (row, col) of the grid."""
    vl, wsp = ROWS[row], COLS[col]
    return vl + wsp


def missing_codes(root=None):
    """The codes of ALL without a stored run under the data root."""
    return [c for c in ALL if not os.path.exists(os.path.join(_common.run_dir(c, root), "run.h5"))]


def _analyze_cached(path, omega):
    f = os.path.join(path, "run.h5")
    st = os.stat(f)
    key = (os.path.abspath(f), st.st_mtime_ns, st.st_size, omega)
    if key not in _CACHE:
        _CACHE[key] = analyze(path, omega=omega)
    return _CACHE[key]


def cot_table(root=None, omega=0.2, codes=ALL):
    """{code: analyze(run) dict} for every code of ``codes`` with a stored run under the data
    root (codes without one are left out: see :func:`missing_codes`). Results are kept in
    memory per file (path, modification time, size), so repeated calls re-read nothing."""
    out = {}
    for c in codes:
        name = parse_code(c).name
        d = _common.run_dir(name, root)
        if not os.path.exists(os.path.join(d, "run.h5")):
            continue
        try:
            out[name] = _analyze_cached(d, omega)
        except LampreyError as exc:
            raise LampreyError(f"{name}: {exc}") from None
    return out


def _fmt(v):
    if not np.isfinite(v):
        return "–"
    return f"{v:.0f}" if abs(v) >= 100 else f"{v:.3g}"


def heatmap(ax, table, key, title, unit):
    """One grid of ``key`` values coloured by the ratio to the reference. Returns the image."""
    vals = np.full((len(ROWS), len(COLS)), np.nan)
    for i in range(len(ROWS)):
        for j in range(len(COLS)):
            c = code_at(i, j)
            if c in table:
                vals[i, j] = table[c][key]
    ok = np.isfinite(vals) & (vals > 0)
    if not ok.any():
        raise LampreyError(f"no finite positive {key} among the stored runs")
    ref_note = ""
    if REFERENCE in table and np.isfinite(table[REFERENCE][key]) and table[REFERENCE][key] > 0:
        ref = table[REFERENCE][key]
    else:
        ref = float(np.exp(np.mean(np.log(vals[ok]))))
        ref_note = f" ({REFERENCE} missing: relative to the geometric mean {_fmt(ref)})"
    ratio = np.where(ok, vals / ref, np.nan)
    r = max(float(np.nanmax(np.abs(np.log(ratio[ok])))), np.log(1.2))
    norm = LogNorm(vmin=np.exp(-r), vmax=np.exp(r))
    im = ax.imshow(np.ma.masked_invalid(ratio), cmap="RdBu_r", norm=norm, aspect="auto")
    for i in range(len(ROWS)):
        for j in range(len(COLS)):
            c = code_at(i, j)
            if c not in table:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="0.85", edgecolor="0.6", hatch="//",
                                       lw=0.5))
                ax.text(j, i, f"{c}\nno run", ha="center", va="center", fontsize=8, color="0.35")
                continue
            v = vals[i, j]
            dark = ok[i, j] and abs(np.log(ratio[i, j])) > 0.6 * r
            ax.text(j, i, f"{c}\n{_fmt(v)}", ha="center", va="center", fontsize=8.5,
                    color="white" if dark else "k")
            if c == REFERENCE:
                ax.add_patch(Rectangle((j - 0.47, i - 0.47), 0.94, 0.94, fill=False, ls=":", lw=2, edgecolor="k"))
    ax.set_xticks(range(len(COLS)), [f"{w}\n{sp}" for w, sp in COLS])
    ax.set_yticks(range(len(ROWS)), ROWS)
    ax.set_xticks(np.arange(-0.5, len(COLS)), minor=True)
    ax.set_yticks(np.arange(-0.5, len(ROWS)), minor=True)
    ax.grid(which="minor", color="white", lw=1.5)
    ax.tick_params(which="minor", length=0)
    for x in (1.5, 3.5):
        ax.axvline(x, color="k", lw=1.2)
    ax.set_xlabel("work-dependent deactivation (0/W), series spring (S stiff, σ calcium-dependent, 0 soft)")
    ax.set_ylabel("velocity, length dependence")
    ax.set_title(f"{title} ({unit}){ref_note}", loc="left", fontsize=10)
    return im


def mean_table(tables, keys=("CoT", "CP", "U_Ls")):
    """{code: {key: geometric mean over the tables}} for the codes present in every table."""
    codes = [c for c in ALL if all(c in t for t in tables)]
    return {c: {k: float(np.exp(np.mean([np.log(t[c][k]) for t in tables]))) for k in keys} for c in codes}


def _thin(ticks, gap):
    """The ticks, ascending, less those within `gap` in log of one kept before them, going outwards from 1."""
    keep = []
    for v in sorted(ticks, key=lambda v: abs(np.log(v))):    # outwards from 1
        if all(abs(np.log(v / k)) >= gap for k in keep):
            keep.append(v)
    return sorted(keep)


def make_figure(root=None, omega=0.2, roots=None, table=None, label=None):
    """The figure from the runs under `root` (default: the data root), or, with ``roots``,
    from the geometric mean over several sets of runs of the same codes, or from a ready
    ``table`` {code: {"CoT", "CP", ...}} (e.g. the medians of ensembles, figures/_ensemble.medians)
    whose origin ``label`` names in the title."""
    given = table is not None
    if given:
        miss = [c for c in ALL if c not in table]
    elif roots:
        table = mean_table([cot_table(r, omega) for r in roots])
        miss = [c for c in ALL if c not in table]
    else:
        table = cot_table(root, omega)
        miss = missing_codes(root)
    if not table:
        raise LampreyError(f"no stored runs under {roots or root or _common.data_root()}"
                           if label is None else f"no runs in the table ({label})")
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.6), constrained_layout=True)
    for ax, key, ttl, unit in ((axes[0], "CoT", "A  cost of transport", "mJ cm⁻¹ g⁻¹"),
                               (axes[1], "CP", "B  power coefficient $C_P$", "dimensionless")):
        im = heatmap(ax, table, key, ttl, unit)
        cb = fig.colorbar(im, ax=ax, shrink=0.9, pad=0.01)
        cb.set_label(f"{key} / {key}({REFERENCE})")
        lo, hi = im.norm.vmin, im.norm.vmax
        ticks = _thin([v for v in RATIO_TICKS if lo <= v <= hi], np.log(hi / lo) / 14)
        cb.ax.minorticks_off()
        cb.set_ticks(ticks, labels=[f"{v:.2g}" for v in ticks])
    sup = f"Fig. 10: steady swimming, ω = {omega:g}; {len(table)} of 24 codes"
    if given:
        sup += f", {label}" if label else ""
    elif roots:
        sup += f", geometric mean of {len(roots)} runs each"
    if miss:
        sup += f" ({len(miss)} without a run)"
    fig.suptitle(sup, fontsize=10)
    return fig


if __name__ == "__main__":
    _common.cli(make_figure, "fig10_cot_heatmap", __doc__)

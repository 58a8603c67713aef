"""Fig. 9: peak normalized muscle force in five regions along the active body (paper §3.2).

The paper plots "the force scaled by the peak isometric force at that point along the body",
i.e. Pc = force / (Fmax·taper) = λ·α·Caf (force / P0), not the force relative to its own
maximum; that is what is drawn here. For every stored muscle segment of the active body
(s ≥ head_passive·L, both sides) the peak of Pc is taken in each whole tail-beat cycle of the
steady window (after 6 cycles, like the analysis, within the span the muscle output covers)
and averaged over the cycles; the points are the mean over the segments of each of five
equal stretches of the active body, the bars ± one standard deviation over those segments.
Points are offset slightly so all of them can be seen.

The swimmers: the caption says six and the text names VLWσ (red), V0Wσ (blue), V00σ (cyan),
00Wσ (green) and "VLWσ (purple)" again, as the partner of 00Wσ for the effect of
work-dependent deactivation; we read the purple one as VL0σ (the same comparison, W off) and
add 000σ (no nonlinearities) as the sixth, plus the reference 000S (black, dotted), whose Pc
is Caf alone. Codes without a stored run are left out and listed in the title. A few seconds.
"""
import math

import numpy as np

import _common
from _common import plt
from fig07_muscle_state import label, load
from lampreyib.analysis import analysis_window
from lampreyib.codes import parse_code
from lampreyib.errors import LampreyError

SWIMMERS = ("VLWσ", "V0Wσ", "V00σ", "00Wσ", "VL0σ", "000σ", "000S")
COLORS = {"VLWσ": "tab:red", "V0Wσ": "tab:blue", "V00σ": "tab:cyan", "00Wσ": "tab:green", "VL0σ": "tab:purple",
          "000σ": "tab:orange", "000S": "k"}
N_REGIONS = 5


def steady_cycles(run, skip_cycles=6):
    """Whole cycles [(a, b), ...] of the steady window that the muscle output covers."""
    t = np.asarray(run["muscle"]["t"])
    period = run.config.get("activation", {}).get("period", 1.0)
    t0, t1 = analysis_window(float(t[-1]), period, skip_cycles)
    t0 = max(t0, math.ceil(float(t[0]) / period - 1e-9) * period)
    n = int(math.floor((t1 - t0) / period + 1e-9))
    if n < 1:
        raise LampreyError(f"{run.dir}: the muscle output ({t[0]:g}–{t[-1]:g} s) holds no whole steady cycle")
    return [(t0 + k * period, t0 + (k + 1) * period) for k in range(n)]


def peak_force(run, n_regions=N_REGIONS, skip_cycles=6):
    """Peak Pc per region of the active body: dict with edges and centres (s/L), mean and std
    over the segments of each region, n (segments), the per-segment peaks and their s/L, and
    the cycles used."""
    m, st = run["muscle"], run["static"]
    L = run.metadata["length"]
    passive = run.config.get("body", {}).get("head_passive", 0.12)
    s = np.asarray(st["s_muscle"]) / L
    seg = np.flatnonzero(s >= passive)
    t = np.asarray(m["t"])
    Pc = np.asarray(m["Pc"], float)
    cycles = steady_cycles(run, skip_cycles)
    peaks = []
    for a, b in cycles:
        sel = (t >= a - 1e-9) & (t < b - 1e-9)
        peaks.append(Pc[sel][:, seg].max(axis=0))
    peak = np.mean(peaks, axis=0)
    edges = np.linspace(passive, 1.0, n_regions + 1)
    which = np.clip(np.searchsorted(edges, s[seg], side="right") - 1, 0, n_regions - 1)
    mean = np.array([peak[which == k].mean() if np.any(which == k) else np.nan for k in range(n_regions)])
    std = np.array([peak[which == k].std() if np.any(which == k) else np.nan for k in range(n_regions)])
    return {"edges": edges, "centres": 0.5 * (edges[1:] + edges[:-1]), "mean": mean, "std": std,
            "n": np.bincount(which, minlength=n_regions), "peak": peak, "s": s[seg], "cycles": cycles}


def make_figure(codes=SWIMMERS, root=None, n_regions=N_REGIONS):
    have, missing = [], []
    for c in codes:
        try:
            have.append((parse_code(c).name, load(c, root)))
        except LampreyError:
            missing.append(parse_code(c).name)
    if not have:
        raise LampreyError(f"none of {', '.join(codes)} has a stored run under {root or _common.data_root()}")
    fig, ax = plt.subplots(figsize=(7.5, 4.8), constrained_layout=True)
    cyc = set()
    for i, (c, run) in enumerate(have):
        p = peak_force(run, n_regions)
        x = p["centres"] + (i - (len(have) - 1) / 2) * 0.012
        ls = ":" if c == "000S" else "-"
        ax.errorbar(x, p["mean"], yerr=p["std"], color=COLORS.get(c, None), ls=ls, marker="o", ms=5, capsize=2,
                    lw=1.5, label=label(c, run))
        cyc.add((p["cycles"][0][0], p["cycles"][-1][1]))
    for e in p["edges"]:
        ax.axvline(e, color="0.9", lw=0.8, zorder=0)
    ax.set(xlabel="region of the active body: centre s/L (head at 0)",
           ylabel="peak $P_c$ = force / isometric force there", xlim=(p["edges"][0], 1.0))
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8, frameon=False, loc="lower left", ncol=2)
    win = "; ".join(f"t = {a:g}–{b:g} s" for a, b in sorted(cyc))
    ttl = f"Fig. 9: peak normalized force in {n_regions} regions (mean ± sd over segments; per-cycle peaks, {win})"
    if missing:
        ttl += f"\nno run: {', '.join(missing)}"
    ax.set_title(ttl, fontsize=9)
    return fig


if __name__ == "__main__":
    _common.cli(make_figure, "fig09_peak_force", __doc__)

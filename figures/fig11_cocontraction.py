"""Fig. 11: work-dependent deactivation and co-contraction, VL00 (black) against VLW0 (red),
paper §3.4.

The panels of Fig. 7 (figures/fig07_muscle_state.py, whose functions this reuses) for the two
swimmers with velocity and length dependence and a soft series spring, without and with
work-dependent deactivation, over t = 7–9 s (the last 2 s of the muscle output when that
window is not stored; the title says so), averaged over the middle 18 % of the body. Without
WDD, Caf stays high after the stimulus ends, so when the opposite side contracts it
lengthens a still-active muscle: an eccentric contraction that, with the velocity dependence
(α > 1 for vc > 0), gives the second force peak. Panel G shades, for each swimmer in its
colour, where the left side is lengthening (vc > 0) while the right side is stimulated, and
its legend gives the share of the force impulse ∫Pc dt produced there ("eccentric share").
A few seconds.
"""
import numpy as np

import _common
import fig07_muscle_state as f7
from lampreyib.codes import parse_code
from lampreyib.errors import LampreyError

CODES = ("VL00", "VLW0")


def eccentric_share(series):
    """Fraction of ∫Pc dt of the left mid-body produced while it lengthens (vc > 0) and the
    opposite side is stimulated, and the boolean mask of those samples."""
    t, Pc = series["t"], series["Pc"]
    mask = (series["vc"] > 0) & series["active_opp"]
    total = np.trapezoid(Pc, t)
    ecc = np.trapezoid(np.where(mask, Pc, 0.0), t)
    if not total > 0:
        raise LampreyError("no force in the window: cannot compute the eccentric share")
    return float(ecc / total), mask


def make_figure(codes=CODES, t0=7.0, t1=9.0, root=None, colors=f7.COLORS):
    fig = f7.make_figure(codes, t0, t1, root, colors, title="Fig. 11")
    runs = [f7.load(c, root) for c in codes]
    a, b, _ = f7.common_window(runs, t0, t1)
    axG = fig.axes[6]
    shares = []
    for run, code, col in zip(runs, codes, colors):
        s = f7.midbody_series(run, a, b)
        share, mask = eccentric_share(s)
        axG.fill_between(s["t"], 0, s["Pc"], where=mask, color=col, alpha=0.18, lw=0, step="mid")
        shares.append(f"{parse_code(code).name} {100 * share:.0f} %")
    axG.set_title("G  force; shaded: lengthening while the opposite side is stimulated\n"
                  f"eccentric share of ∫$P_c$dt: {', '.join(shares)}", loc="left", fontsize=9)
    return fig


if __name__ == "__main__":
    _common.cli(make_figure, "fig11_cocontraction", __doc__)

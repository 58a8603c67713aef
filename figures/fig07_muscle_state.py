"""Fig. 7: the muscle state of a swimmer with all nonlinearities off (000S, black) against one
with all on (VLWσ, red), paper §3.1.

Time series over t = 7–9 s (a parameter), each averaged over the segments of one side (left)
whose midpoint lies in the middle 18 % of the body (|s/L − 0.5| ≤ 0.09): (A) contractile length
lc (L0), (B) length factor λ(lc), (C) contractile velocity vc (L0/s), (D) velocity factor
α(vc), (E) work-dependent deactivation m, (F) bound calcium Caf, (G) force Pc = λ·α·Caf
(force / (Fmax·taper), i.e. relative to the isometric force at that point of the body) and
(H) Pc of the opposite (right) side over the same stretch of body. The thick parts of the
curves are where that side is stimulated (stim = 1 for at least half of the averaged
segments). (I) the midlines of both swimmers at five instants of the last cycle of the window,
in the frame of each swimmer's centre of mass.

Read from the stored runs (compact or full form) through figures/_common.load_run; when the
muscle output does not cover the requested window, the last 2 s it does cover are shown and
the title says so. Fig. 11 reuses these functions. A few seconds.
"""
import warnings

import numpy as np

import _common
from _common import plt
from lampreyib.codes import parse_code
from lampreyib.errors import LampreyError

MID_FRACTION = 0.18          # the paper's "middle 18 % of the body"
COLORS = ("k", "tab:red")    # the paper's black (first code) and red (second code)
LEFT, RIGHT = 0, 1           # static["side"] values
QUANTITIES = (                # (key in series, panel title, y label)
    ("lc", "A  contractile length", "$l_c$ ($L_0$)"),
    ("lam", "B  length factor", "$\\lambda(l_c)$"),
    ("vc", "C  contractile velocity", "$v_c$ ($L_0$/s; < 0 shortening)"),
    ("alpha", "D  velocity factor", "$\\alpha(v_c)$"),
    ("m", "E  work-dependent deactivation", "$m$"),
    ("Caf", "F  bound calcium", "$Ca_f$"),
    ("Pc", "G  force", "$P_c$ (force / isometric force)"),
    ("Pc_opp", "H  force, opposite side", "$P_c$ opposite side"),
)


def load(code, root=None):
    """The stored run of ``code`` (LampreyError if missing). Warns when the run's own
    configuration names another code (then ``run.code_note`` says so, for labels)."""
    run = _common.load_run(code, root)
    want = parse_code(code).name
    have = run.config.get("code")
    run.code_note = ""
    if have is not None and parse_code(have).name != want:
        run.code_note = f" [run config: {parse_code(have).name}]"
        warnings.warn(f"{run.dir}: stored under {want} but its configuration says {parse_code(have).name}")
    return run


def label(code, run):
    return parse_code(code).name + getattr(run, "code_note", "")


def common_window(runs, t0, t1, group="muscle", fallback=2.0):
    """(t0, t1, note): the requested window if every run's ``group`` output covers it, else the
    last ``fallback`` seconds covered by all of them, with a note saying so. LampreyError if the
    runs share less than one sample interval."""
    lo = max(float(r[group]["t"][0]) for r in runs)
    hi = min(float(r[group]["t"][-1]) for r in runs)
    eps = 1e-6
    if t0 >= lo - eps and t1 <= hi + eps and t1 > t0:
        return t0, t1, ""
    dt = max(float(np.median(np.diff(r[group]["t"]))) for r in runs)
    if hi - lo < dt:
        raise LampreyError(f"the {group} output of the runs shares no time span (covers {lo:g}–{hi:g} s)")
    a, b = max(lo, hi - fallback), hi
    return a, b, (f"t = {t0:g}–{t1:g} s not in the {group} output ({lo:g}–{hi:g} s): "
                  f"showing the last {b - a:g} s, t = {a:g}–{b:g} s")


def region(run, centre=0.5, fraction=MID_FRACTION, side=LEFT):
    """Indices of the stored segments of ``side`` whose midpoint lies within ``fraction``·L
    centred on ``centre``·L (LampreyError if there are none)."""
    st = run["static"]
    L = run.metadata["length"]
    s = np.asarray(st["s_muscle"]) / L
    idx = np.flatnonzero((np.abs(s - centre) <= fraction / 2 + 1e-12) & (np.asarray(st["side"]) == side))
    if idx.size == 0:
        raise LampreyError(f"{run.dir}: no stored muscle segment of side {side} within s/L = "
                           f"{centre - fraction / 2:g}–{centre + fraction / 2:g}")
    return idx


def midbody_series(run, t0, t1, centre=0.5, fraction=MID_FRACTION):
    """Muscle state averaged over the mid-body segments of the left side, for t in [t0, t1]:
    dict of t and lc, lam, vc, alpha, m, Caf, Pc (left), Pc_opp (right side, same stretch),
    active / active_opp (stim = 1 for at least half of the segments), n / n_opp (segments)."""
    m = run["muscle"]
    t = np.asarray(m["t"])
    sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    if sel.sum() < 2:
        raise LampreyError(f"{run.dir}: no muscle samples in t = {t0:g}–{t1:g} s "
                           f"(muscle output covers {t[0]:g}–{t[-1]:g} s)")
    iL = region(run, centre, fraction, LEFT)
    iR = region(run, centre, fraction, RIGHT)
    out = {"t": t[sel], "n": iL.size, "n_opp": iR.size}
    for k in ("lc", "lam", "vc", "alpha", "m", "Caf", "Pc"):
        out[k] = np.asarray(m[k][sel][:, iL], float).mean(axis=1)
    out["Pc_opp"] = np.asarray(m["Pc"][sel][:, iR], float).mean(axis=1)
    out["active"] = np.asarray(m["stim"][sel][:, iL], float).mean(axis=1) >= 0.5
    out["active_opp"] = np.asarray(m["stim"][sel][:, iR], float).mean(axis=1) >= 0.5
    return out


def plot_active(ax, t, y, active, color, label=None, lw=1.0, lw_active=2.8):
    """A thin curve with its stimulated stretches drawn thick."""
    ax.plot(t, y, color=color, lw=lw, label=label)
    ya = np.where(active, y, np.nan)
    ax.plot(t, ya, color=color, lw=lw_active, solid_capstyle="butt")


def waveforms(run, t0, t1, n=5):
    """Midlines (in L, relative to the centre of mass) at ``n`` instants of the last whole
    cycle (1 s) before t1 that the node output covers: list of (t, x, y)."""
    nodes, energy = run["nodes"], run["energy"]
    tn = np.asarray(nodes["t"])
    L = run.metadata["length"]
    period = run.config.get("activation", {}).get("period", 1.0)
    b = min(t1, tn[-1])
    a = max(tn[0], b - period)
    ts = np.linspace(a, b, n, endpoint=False)
    mid = np.asarray(run["static"]["midline"])
    out = []
    for tt in ts:
        k = int(np.argmin(np.abs(tn - tt)))
        X = np.asarray(nodes["X"][k][mid], float)
        cx = np.interp(tn[k], energy["t"], energy["com"][:, 0])
        cy = np.interp(tn[k], energy["t"], energy["com"][:, 1])
        out.append((tn[k], (X[:, 0] - cx) / L, (X[:, 1] - cy) / L))
    return out


def make_figure(codes=("000S", "VLWσ"), t0=7.0, t1=9.0, root=None, colors=COLORS, title="Fig. 7"):
    """Panels A–I for two codes (first black, second red)."""
    runs = [load(c, root) for c in codes]
    a, b, note = common_window(runs, t0, t1)
    series = [midbody_series(r, a, b) for r in runs]
    labels = [label(c, r) for c, r in zip(codes, runs)]
    fig = plt.figure(figsize=(11, 12), constrained_layout=True)
    gs = fig.add_gridspec(5, 2, height_ratios=[1, 1, 1, 1, 1.1])
    axes = []
    for i, (key, ttl, yl) in enumerate(QUANTITIES):
        ax = fig.add_subplot(gs[i // 2, i % 2], sharex=axes[0] if axes else None)
        for s, col, lab in zip(series, colors, labels):
            act = s["active_opp"] if key == "Pc_opp" else s["active"]
            plot_active(ax, s["t"], s[key], act, col, lab)
        ax.set(ylabel=yl)
        ax.set_title(ttl, loc="left", fontsize=10)
        if i >= 6:
            ax.set_xlabel("t (s)")
        axes.append(ax)
    axes[0].legend(fontsize=8, loc="best", frameon=False)
    axes[-1].set_ylim(axes[-2].get_ylim())
    axI = fig.add_subplot(gs[4, :])
    for r, col, lab in zip(runs, colors, labels):
        for k, (tt, x, y) in enumerate(waveforms(r, a, b)):
            axI.plot(x, y, color=col, lw=1.2, alpha=0.35 + 0.65 * k / 4, label=lab if k == 0 else None)
    axI.set_aspect("equal")
    axI.set(xlabel="x − x_com (L); swimming towards −x", ylabel="y − y_com (L)")
    axI.set_title(f"I  midlines at 5 instants of the last cycle before t = {b:g} s", loc="left", fontsize=10)
    axI.legend(fontsize=8, frameon=False, loc="upper right")
    where = (f"left side, mean of segments at s/L = {0.5 - MID_FRACTION / 2:.2f}–{0.5 + MID_FRACTION / 2:.2f} "
             f"({series[0]['n']} and {series[1]['n']} stored segments); thick: stimulated")
    names = [{"k": "black", "tab:red": "red"}.get(c, c) for c in colors]
    head = f"{title}: {labels[0]} ({names[0]}) vs {labels[1]} ({names[1]}), t = {a:g}–{b:g} s\n{where}"
    if note:
        head += "\n" + note
    fig.suptitle(head, fontsize=10)
    return fig


if __name__ == "__main__":
    _common.cli(make_figure, "fig07_muscle_state", __doc__)

"""Fig. 5: the lamprey body (paper §2.2).

(A) the whole body (Kern & Koumoutsakos width profile), the passive head shaded, and the
stimulated muscles of both sides at one instant of the activation wave; (B) a close-up of the
nodes and springs in the mid-body: midline, lateral collagen + muscle, cross links, diagonals
and ties; (C) flexural rigidity along the body from the static bending test of the passive
body (measured EI = moment/curvature) against the target E·w³/12, and the relative error.
Computed from the model (about 1 s).
"""
import numpy as np

import _common
from _common import plt
from lampreyib import activation as A
from lampreyib import body as B

COLORS = {"midline": "k", "left": "tab:red", "right": "tab:red", "cross_left": "tab:blue",
          "cross_right": "tab:blue", "diag_left": "tab:green", "diag_right": "tab:green",
          "tie_left": "tab:orange", "tie_right": "tab:orange"}
LABELS = {"midline": "midline (stiff)", "left": "lateral: collagen + muscle", "cross_left": "cross",
          "diag_left": "diagonal", "tie_left": "tie"}


def make_figure(config=None, t_snap=1.45):
    body = B.build_body(config)
    L = body.length
    X = body.X0
    fig = plt.figure(figsize=(11, 7.6), constrained_layout=True)
    gs = fig.add_gridspec(3, 2, height_ratios=[0.9, 1, 1], width_ratios=[1, 1.35])

    # (A) the whole body
    axA = fig.add_subplot(gs[0, :])
    xl, yl = X[body.left, 0], X[body.left, 1]
    xr, yr = X[body.right, 0], X[body.right, 1]
    axA.fill(np.concatenate([xl, xr[::-1]]), np.concatenate([yl, yr[::-1]]), color="0.88", lw=0)
    axA.plot(xl, yl, color="0.4", lw=0.8)
    axA.plot(xr, yr, color="0.4", lw=0.8)
    axA.plot(X[body.midline, 0], X[body.midline, 1], color="k", lw=0.6)
    sp = body.config.head_passive * L
    axA.axvspan(X[0, 0], X[0, 0] + sp, color="0.75", alpha=0.5, lw=0)
    axA.text(X[0, 0] + sp / 2, 0.75 * body.w_max, "passive\nhead", ha="center", va="bottom", fontsize=8)
    wave = A.ActivationWave(length=L, passive=body.config.head_passive)
    for side, (xs, ys), col, lab in ((A.LEFT, (xl, yl), "tab:red", "left"), (A.RIGHT, (xr, yr), "tab:blue", "right")):
        u = wave.stimulus(t_snap, body.s_muscle, side)
        on = np.flatnonzero(u > 0)
        for i in on:
            axA.plot(xs[i:i + 2], ys[i:i + 2], color=col, lw=3, solid_capstyle="butt")
        axA.plot([], [], color=col, lw=3, label=f"{lab} side stimulated at t = {t_snap:g} s")
    axA.set_aspect("equal")
    axA.set_ylim(-1.1 * body.w_max, 1.3 * body.w_max)
    axA.set(xlabel="x (cm); head at left, arclength s from the head", ylabel="y (cm)",
            title=f"A  body shape: L = 4π cm, w_max = {body.w_max:.3f} cm (0.08 L), "
                  f"{body.structure.n_nodes} nodes, {body.structure.n_links} links")
    axA.legend(loc="upper right", fontsize=8, ncol=2, frameon=False)

    # (B) close-up of the nodes and springs in the mid-body
    axB = fig.add_subplot(gs[1:, 0])
    s0, span = 0.45 * L, 0.42
    x0, x1 = X[0, 0] + s0, X[0, 0] + s0 + span
    st = body.structure
    xa, xb = X[st.link_a], X[st.link_b]
    vis = (np.maximum(xa[:, 0], xb[:, 0]) >= x0) & (np.minimum(xa[:, 0], xb[:, 0]) <= x1)
    order = ["tie_left", "tie_right", "diag_left", "diag_right", "cross_left", "cross_right", "left", "right",
             "midline"]
    widths = {"midline": 2.0, "left": 2.0, "right": 2.0}
    for g in order:
        idx = np.arange(st.n_links)[body.links[g]]
        idx = idx[vis[idx]]
        for k in idx:
            axB.plot([xa[k, 0], xb[k, 0]], [xa[k, 1], xb[k, 1]], color=COLORS[g], lw=widths.get(g, 0.7),
                     alpha=1.0 if g in widths else 0.8, zorder=3 if g in widths else 2)
        if g in LABELS:
            axB.plot([], [], color=COLORS[g], lw=widths.get(g, 0.9), label=LABELS[g])
    nv = (X[:, 0] >= x0) & (X[:, 0] <= x1)
    axB.plot(X[nv, 0], X[nv, 1], "o", ms=2.2, color="k", zorder=4, label="nodes")
    axB.set_xlim(x0, x1)
    axB.set_ylim(-0.03, 0.5 * body.w_max + 0.03)
    axB.set_aspect("equal")
    axB.set(xlabel="x (cm)", ylabel="y (cm)")
    axB.set_title(f"B  left half at s = {s0 / L:.2f}–{(s0 + span) / L:.3f} L (right: mirror image)\n"
                  f"lateral spacing Δs = L/320 = {body.ds * 10:.3f} mm; diagonals span "
                  f"±{body.config.diag_span * body.w_max:.2f} cm", fontsize=10)
    axB.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=8, ncol=3, frameon=False)

    # (C) flexural rigidity from the bending test
    t = B.bending_test(body)
    err = B.ei_errors(body, t)
    s = t["s"] / L
    axC = fig.add_subplot(gs[1, 1])
    axC.semilogy(s, t["EI_target"], color="k", lw=2, label="target $E w^3/12$")
    axC.semilogy(s, t["EI_measured"], ".", ms=3, color="tab:red", label="measured: moment / section curvature")
    ml = np.where(t["EI_midline"] > 0, t["EI_midline"], np.nan)
    ml[s > 0.93] = np.nan  # the window of one half-width reaches the floor and the tip there
    axC.semilogy(s, ml, "-", lw=0.8, color="tab:blue", alpha=0.8,
                 label="measured: moment / midline curvature (window ±w/2)")
    floor_s = s[body.config.width_of(t["s"]) <= body.config.width_floor * body.w_max]
    for axx in (axC,):
        axx.axvspan(0, body.config.head_passive, color="0.85", lw=0)
        if floor_s.size:
            axx.axvspan(floor_s[floor_s > 0.5].min(), 1, color="0.92", lw=0)
    axC.set(ylabel="EI (dyn cm² / cm)", xlim=(0, 1), ylim=(1e2, 2e6),
            title=f"C  bending test of the passive body (κ0 = {t['kappa0']:g} /cm, no fluid)")
    axC.legend(fontsize=8, loc="lower left")
    axC2 = fig.add_subplot(gs[2, 1], sharex=axC)
    axC2.axhline(0, color="k", lw=0.8)
    axC2.plot(s, 100 * t["rel_error"], ".", ms=3, color="tab:red")
    axC2.axvspan(0, body.config.head_passive, color="0.85", lw=0)
    if floor_s.size:
        axC2.axvspan(floor_s[floor_s > 0.5].min(), 1, color="0.92", lw=0)
    axC2.set(xlabel="s / L   (grey: passive head; light grey: stiffness floor)",
             ylabel="EI error (%)", ylim=(-40, 60))
    axC2.text(0.5, 0.95, f"active body outside the floor: median |error| {100 * err['median']:.1f} %, "
                         f"90 % of cells within {100 * err['p90']:.1f} %,\nworst {100 * err['worst']:.0f} % "
                         f"at s = {err['s_worst'] / L:.3f} L (the kink of the width profile at 0.95 L)",
              transform=axC2.transAxes, ha="center", va="top", fontsize=8)
    return fig


if __name__ == "__main__":
    _common.cli(make_figure, "fig05_body", __doc__)

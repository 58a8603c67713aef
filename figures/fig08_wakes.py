"""Fig. 8: bodies and wakes of 000S and VLWσ overlaid at several instants (paper §3.1).

Each panel is one instant of both runs on the same axes (body lengths, the fixed
computational frame; the swimmers swim towards −x). The vorticity of VLWσ is the colour image
(blue clockwise, red counter-clockwise, like the paper; symmetric fixed limits ±``w_lim``
1/s), the vorticity of 000S is drawn as contour lines at ±``contour_frac``·``w_lim`` (grey;
solid counter-clockwise, dashed clockwise), and the bodies are outlines: VLWσ black, 000S grey
(the paper's colours). The outlines are the stored midline widened by the body's width
profile w(s) (lampreyib.body.BodyConfig.width_of) along its normals.

The instants default to four vorticity frame times common to both runs, spread evenly from a
quarter of the run to its end. Read from the stored runs (they must hold the optional
``vorticity`` group); a few seconds. Movies S1–S3 (figures/movies.py) use the same helpers.
"""
import numpy as np

import _common
from _common import plt
from fig07_muscle_state import label, load
from lampreyib.body import BodyConfig
from lampreyib.errors import LampreyError

W_LIM = 20.0          # colour limits of the vorticity, ±W_LIM 1/s (a display choice)
CONTOUR_FRAC = 0.3    # contour level of the second run's vorticity, in W_LIM
BODY_COLORS = {"000S": "0.55", "VLWσ": "k"}


def vorticity_group(run):
    if "vorticity" not in run:
        raise LampreyError(f"{run.dir}: the run holds no vorticity frames (compact it with vorticity=True)")
    return run["vorticity"]


def vorticity_extent(run):
    """imshow extent (left, right, bottom, top) in cm of the stored vorticity frames: sample
    [j, i] lies at origin + (i, j)·h_w + offset, the vorticity living on the cell corners and a
    compacted frame being the mean over blocks of corners (offset (h_w − h)/2)."""
    w = vorticity_group(run)["w"]
    grid = run.metadata.get("grid", {})
    h = float(grid.get("h", 1.0))
    hw = float(run.metadata.get("vorticity_h", h))
    ox, oy = grid.get("origin", (0.0, 0.0))
    off = 0.5 * (hw - h)
    ny, nx = w.shape[1:]
    return (ox + off - hw / 2, ox + off + (nx - 0.5) * hw, oy + off - hw / 2, oy + off + (ny - 0.5) * hw)


def domain(run):
    """(Lx, Ly) of the fluid domain in cm."""
    g = run.metadata["grid"]
    return g["nx"] * g["h"], g["ny"] * g["h"]


def nearest(t, tt, what, run, tol=None):
    """Index of the sample of ``t`` nearest to ``tt`` (LampreyError if farther than ``tol``,
    default one sample interval)."""
    t = np.asarray(t)
    k = int(np.argmin(np.abs(t - tt)))
    tol = tol if tol is not None else (float(np.median(np.diff(t))) if t.size > 1 else 1e-9)
    if abs(t[k] - tt) > tol + 1e-9:
        raise LampreyError(f"{run.dir}: no {what} frame at t = {tt:g} s ({what} frames cover {t[0]:g}–{t[-1]:g} s)")
    return k


def width_profile(run):
    """Full width w(s) [cm] at the stored midline nodes (arclength from the head of the
    reference body, the midline nodes being equally spaced)."""
    L = run.metadata["length"]
    n = len(run["static"]["midline"])
    cfg = {k: v for k, v in run.config.get("body", {}).items() if k in BodyConfig.__dataclass_fields__}
    cfg["length"] = L
    return BodyConfig(**cfg).width_of(np.linspace(0.0, L, n))


def outline(X, width):
    """Closed body outline (M, 2) from a midline X (n, 2) and the full width at its nodes."""
    d = np.gradient(X, axis=0)
    d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
    nrm = np.column_stack([-d[:, 1], d[:, 0]])
    a = X + 0.5 * width[:, None] * nrm
    b = X - 0.5 * width[:, None] * nrm
    return np.vstack([a, b[::-1], a[:1]])


def body_at(run, tt, width=None):
    """(midline (n, 2), outline) in cm at the node frame nearest to ``tt``."""
    nodes = run["nodes"]
    k = nearest(nodes["t"], tt, "node", run)
    X = np.asarray(nodes["X"][k][np.asarray(run["static"]["midline"])], float)
    return X, outline(X, width_profile(run) if width is None else width)


def common_times(runs, n=4, times=None):
    """Vorticity frame times shared by all runs: ``times`` snapped to the frames, or ``n``
    spread evenly from a quarter of the shared span to its end."""
    ts = [np.asarray(vorticity_group(r)["t"]) for r in runs]
    lo, hi = max(t[0] for t in ts), min(t[-1] for t in ts)
    if hi <= lo:
        raise LampreyError("the vorticity frames of the runs share no time span")
    t0 = ts[0]
    want = np.linspace(lo + 0.25 * (hi - lo), hi, n) if times is None else np.asarray(times, float)
    out = []
    for tt in want:
        if tt < lo - 1e-6 or tt > hi + 1e-6:
            raise LampreyError(f"no vorticity frame at t = {tt:g} s in every run (shared frames: {lo:g}–{hi:g} s)")
        out.append(float(t0[nearest(t0, tt, "vorticity", runs[0])]))
    return out


def view_box(runs, times, L, behind=2.0, ahead=0.4, half_height=0.75):
    """(x0, x1, y0, y1) in cm covering every body at ``times`` plus ``behind`` L of wake and
    ``ahead`` L in front (the swimmers swim towards −x), clipped to the domain."""
    xs, ys = [], []
    for r in runs:
        for tt in times:
            X, _ = body_at(r, tt)
            xs.append(X[:, 0])
            ys.append(X[:, 1])
    xs, ys = np.concatenate(xs), np.concatenate(ys)
    Lx, Ly = domain(runs[0])
    yc = 0.5 * (ys.min() + ys.max())
    return (max(0.0, xs.min() - ahead * L), min(Lx, xs.max() + behind * L),
            max(0.0, yc - half_height * L), min(Ly, yc + half_height * L))


def draw_wake(ax, runs, codes, tt, box, w_lim=W_LIM, contour_frac=CONTOUR_FRAC, colors=None):
    """One instant: the colour vorticity of runs[1], contours of runs[0]'s, both outlines.
    Returns the image (for a colorbar). Axes in body lengths."""
    L = runs[0].metadata["length"]
    colors = colors or [BODY_COLORS.get(c, "k") for c in codes]
    bg, fg = runs[1], runs[0]
    kb = nearest(vorticity_group(bg)["t"], tt, "vorticity", bg)
    ext = np.asarray(vorticity_extent(bg)) / L
    im = ax.imshow(np.asarray(vorticity_group(bg)["w"][kb], np.float32), origin="lower", extent=ext,
                   cmap="RdBu_r", vmin=-w_lim, vmax=w_lim, interpolation="bilinear")
    kf = nearest(vorticity_group(fg)["t"], tt, "vorticity", fg)
    wf = np.asarray(vorticity_group(fg)["w"][kf], np.float32)
    e = np.asarray(vorticity_extent(fg)) / L
    ny, nx = wf.shape
    xg = np.linspace(e[0], e[1], nx + 1)[:-1] + (e[1] - e[0]) / nx / 2
    yg = np.linspace(e[2], e[3], ny + 1)[:-1] + (e[3] - e[2]) / ny / 2
    lev = contour_frac * w_lim
    ax.contour(xg, yg, wf, levels=[-lev], colors=[colors[0]], linewidths=0.8, linestyles="--")
    ax.contour(xg, yg, wf, levels=[lev], colors=[colors[0]], linewidths=0.8, linestyles="-")
    for r, col in ((fg, colors[0]), (bg, colors[1])):
        _, o = body_at(r, tt)
        ax.fill(o[:, 0] / L, o[:, 1] / L, facecolor="none", edgecolor=col, lw=1.4)
    ax.set_xlim(box[0] / L, box[1] / L)
    ax.set_ylim(box[2] / L, box[3] / L)
    ax.set_aspect("equal")
    return im


def make_figure(codes=("000S", "VLWσ"), times=None, n=4, root=None, w_lim=W_LIM, contour_frac=CONTOUR_FRAC):
    """``n`` panels (or one per entry of ``times``, in s) of the two runs overlaid."""
    runs = [load(c, root) for c in codes]
    L = runs[0].metadata["length"]
    times = common_times(runs, n, times)
    box = view_box(runs, times, L)
    aspect = (box[1] - box[0]) / (box[3] - box[2])
    ncols = 1 if aspect >= 3 or len(times) == 1 else 2
    nrows = -(-len(times) // ncols)
    pw = 9.6 / ncols
    fig, axes = plt.subplots(nrows, ncols, figsize=(11, 1.3 + nrows * (pw / aspect + 0.25)),
                             constrained_layout=True, sharex=True, sharey=True, squeeze=False)
    for ax in axes.ravel()[len(times):]:
        ax.set_visible(False)
    axes = axes.ravel()[:len(times)]
    labels = [label(c, r) for c, r in zip(codes, runs)]
    colors = [BODY_COLORS.get(c, "k") for c in codes]
    for ax, tt in zip(axes, times):
        im = draw_wake(ax, runs, codes, tt, box, w_lim, contour_frac, colors)
        if ax.get_subplotspec().is_first_col():
            ax.set_ylabel("y (L)")
        if ax.get_subplotspec().is_last_row() or ax is axes[-1]:
            ax.set_xlabel("x (L); swimming towards −x")
        ax.text(0.005, 0.96, f"t = {tt:.2f} s", transform=ax.transAxes, va="top", fontsize=9,
                bbox=dict(facecolor="white", edgecolor="none", alpha=0.7, pad=1.5))
    cb = fig.colorbar(im, ax=list(axes), shrink=0.9, extend="both", pad=0.01)
    cb.set_label(f"vorticity of {labels[1]} (1/s)")
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], color=colors[1], lw=1.4, label=f"{labels[1]} body; vorticity: colour"),
               Line2D([], [], color=colors[0], lw=1.4, label=f"{labels[0]} body"),
               Line2D([], [], color=colors[0], lw=0.8, label=f"{labels[0]} vorticity +{contour_frac * w_lim:g} 1/s"),
               Line2D([], [], color=colors[0], lw=0.8, ls="--",
                      label=f"{labels[0]} vorticity −{contour_frac * w_lim:g} 1/s")]
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"Fig. 8: {labels[0]} and {labels[1]} overlaid (fixed frame; blue clockwise, red counter-clockwise)",
                 fontsize=10)
    return fig


if __name__ == "__main__":
    _common.cli(make_figure, "fig08_wakes", __doc__)

"""Movies S1–S3: body and vorticity of 000S (S1) and VLWσ (S2), and the two overlaid (S3).

Each movie shows every stored vorticity frame of the run (20 Hz in the paper profile, played
at 20 frames/s, so simulated time runs at real time: a 10-s run gives a 10-s movie) over the
whole fluid domain, in body lengths, in the fixed frame (the swimmers swim towards −x):
vorticity as a colour image (blue clockwise, red counter-clockwise, symmetric fixed limits as
Fig. 8) and the body outline. S3 overlays the two runs like Fig. 8 (figures/fig08_wakes.py,
whose helpers this uses): VLWσ's vorticity in colour with its body black, 000S's vorticity as
grey contours with its body grey. Frames are rendered with matplotlib (Agg) and written as
WebM (VP9) with OpenCV; each written file is read back with cv2.VideoCapture.

    python figures/movies.py --out DIR        (about 0.1 s per frame)
"""
import argparse
import os

import numpy as np

import _common
from _common import plt
import fig08_wakes as f8
from fig07_muscle_state import label, load
from lampreyib.codes import parse_code
from lampreyib.errors import LampreyError

MOVIES = (("S1", ("000S",)), ("S2", ("VLWσ",)), ("S3", ("000S", "VLWσ")))
SIZE = (960, 400)   # pixels (width, height); even, as VP9 wants
FPS = 20.0
FOURCC = "VP90"
MAX_MB = 3.0        # size budget of one movie


def frame_times(runs):
    """The vorticity frame times shared by all runs (those of the first run inside the span
    every run covers)."""
    ts = [np.asarray(f8.vorticity_group(r)["t"]) for r in runs]
    lo, hi = max(t[0] for t in ts), min(t[-1] for t in ts)
    t = ts[0][(ts[0] >= lo - 1e-9) & (ts[0] <= hi + 1e-9)]
    if t.size < 2:
        raise LampreyError(f"the vorticity frames of {', '.join(str(r.dir) for r in runs)} share fewer than 2 times")
    return t


class Renderer:
    """A reusable matplotlib figure that draws one frame of a movie and returns its RGB array."""

    def __init__(self, runs, codes, times, size=SIZE, w_lim=f8.W_LIM, contour_frac=f8.CONTOUR_FRAC):
        self.runs, self.codes = runs, codes
        self.w_lim, self.contour_frac = w_lim, contour_frac
        self.L = runs[0].metadata["length"]
        self.widths = [f8.width_profile(r) for r in runs]
        self.colors = [f8.BODY_COLORS.get(parse_code(c).name, "k") for c in codes] if len(runs) > 1 else ["k"]
        dpi = 100
        self.fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
        self.ax = self.fig.add_axes([0.06, 0.14, 0.80, 0.76])
        cax = self.fig.add_axes([0.88, 0.14, 0.018, 0.76])
        bg = runs[-1]
        w0 = np.zeros(f8.vorticity_group(bg)["w"].shape[1:], np.float32)
        self.im = self.ax.imshow(w0, origin="lower", extent=np.asarray(f8.vorticity_extent(bg)) / self.L,
                                 cmap="RdBu_r", vmin=-w_lim, vmax=w_lim, interpolation="bilinear")
        cb = self.fig.colorbar(self.im, cax=cax, extend="both")
        cb.set_label(f"vorticity of {parse_code(codes[-1]).name} (1/s)", fontsize=8)
        cb.ax.tick_params(labelsize=7)
        x0, x1, y0, y1 = self.view(times, 0.80 * size[0] / (0.76 * size[1]))
        self.ax.set_xlim(x0 / self.L, x1 / self.L)
        self.ax.set_ylim(y0 / self.L, y1 / self.L)
        self.ax.set_aspect("equal")
        self.ax.set_xlabel("x (L); swimming towards −x", fontsize=8)
        self.ax.set_ylabel("y (L)", fontsize=8)
        self.ax.tick_params(labelsize=7)
        from matplotlib.colors import to_rgba
        face = 0.35 if len(runs) > 1 else 0.9   # overlaid bodies: see-through, so both show
        self.bodies = [self.ax.fill([], [], facecolor=to_rgba(col, face), edgecolor=col, lw=0.9)[0]
                       for col in self.colors]
        self.contours = []
        names = [label(c, r) for c, r in zip(codes, runs)]
        if len(runs) > 1:
            title = (f"{names[1]} (black body, colour vorticity) and {names[0]} (grey body, "
                     f"contours ±{contour_frac * w_lim:g} 1/s)")
        else:
            title = f"{names[0]}: body and vorticity"
        self.ax.set_title(title, fontsize=9)
        self.clock = self.ax.text(0.01, 0.97, "", transform=self.ax.transAxes, va="top", fontsize=9,
                                  bbox=dict(facecolor="white", edgecolor="none", alpha=0.7, pad=1.5))

    def view(self, times, aspect, ahead=0.3, behind=0.6):
        """(x0, x1, y0, y1) in cm: every body of the movie (sampled at 1 s) plus ``ahead`` L in
        front and ``behind`` L behind, the height chosen to fill axes of the given aspect
        (width / height), all within the fluid domain."""
        Lx, Ly = f8.domain(self.runs[-1])
        tt = np.unique(np.r_[times[::max(1, int(round(1.0 / np.median(np.diff(times)))))], times[-1]])
        xs, ys = [], []
        for run, w in zip(self.runs, self.widths):
            for t in tt:
                X, _ = f8.body_at(run, float(t), w)
                xs.append(X[:, 0])
                ys.append(X[:, 1])
        xs, ys = np.concatenate(xs), np.concatenate(ys)
        x0, x1 = max(0.0, xs.min() - ahead * self.L), min(Lx, xs.max() + behind * self.L)
        h = min(Ly, (x1 - x0) / aspect)
        y0 = min(max(0.0, 0.5 * (ys.min() + ys.max()) - h / 2), Ly - h)
        return x0, x1, y0, y0 + h

    def frame(self, tt):
        bg = self.runs[-1]
        k = f8.nearest(f8.vorticity_group(bg)["t"], tt, "vorticity", bg)
        self.im.set_data(np.asarray(f8.vorticity_group(bg)["w"][k], np.float32))
        for c in self.contours:
            c.remove()
        self.contours = []
        if len(self.runs) > 1:
            fg = self.runs[0]
            kf = f8.nearest(f8.vorticity_group(fg)["t"], tt, "vorticity", fg)
            wf = np.asarray(f8.vorticity_group(fg)["w"][kf], np.float32)
            e = np.asarray(f8.vorticity_extent(fg)) / self.L
            ny, nx = wf.shape
            xg = e[0] + (np.arange(nx) + 0.5) * (e[1] - e[0]) / nx
            yg = e[2] + (np.arange(ny) + 0.5) * (e[3] - e[2]) / ny
            lev = self.contour_frac * self.w_lim
            self.contours.append(self.ax.contour(xg, yg, wf, levels=[-lev], colors=[self.colors[0]],
                                                 linewidths=0.6, linestyles="--"))
            self.contours.append(self.ax.contour(xg, yg, wf, levels=[lev], colors=[self.colors[0]],
                                                 linewidths=0.6, linestyles="-"))
        for poly, run, w in zip(self.bodies, self.runs, self.widths):
            _, o = f8.body_at(run, tt, w)
            poly.set_xy(o / self.L)
        self.clock.set_text(f"t = {tt:5.2f} s")
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self):
        plt.close(self.fig)


def check_video(path, n_expected=None):
    """Number of frames, fps and frame size of a written video, read back with OpenCV;
    LampreyError if it is empty or unreadable (or holds other than ``n_expected`` frames)."""
    import cv2
    if not os.path.exists(path) or os.path.getsize(path) == 0:
        raise LampreyError(f"{path}: the video was not written (empty or missing file); OpenCV's VP9 writer failed")
    cap = cv2.VideoCapture(path)
    try:
        if not cap.isOpened():
            raise LampreyError(f"{path}: OpenCV cannot open the written video")
        fps = cap.get(cv2.CAP_PROP_FPS)
        n, shape = 0, None
        while True:
            ok, img = cap.read()
            if not ok:
                break
            n += 1
            shape = img.shape
    finally:
        cap.release()
    if n == 0:
        raise LampreyError(f"{path}: no frame can be read back from the written video")
    if n_expected is not None and n != n_expected:
        raise LampreyError(f"{path}: {n} frames read back, {n_expected} written")
    return {"frames": n, "fps": fps, "shape": shape, "bytes": os.path.getsize(path)}


def _write(path, r, times, fps, progress):
    import cv2
    writer = None
    try:
        it = times
        if progress:
            from tqdm import tqdm
            it = tqdm(times, desc=os.path.basename(path), unit="frame", leave=False)
        for tt in it:
            img = r.frame(float(tt))
            if writer is None:
                h, w = img.shape[:2]
                writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*FOURCC), float(fps), (w, h))
                if not writer.isOpened():
                    raise LampreyError(f"{path}: OpenCV cannot open a {FOURCC} (WebM) writer for {w}×{h} frames")
            writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    finally:
        if writer is not None:
            writer.release()
        r.close()
    return check_video(path, len(times))


def make_movie(path, codes, root=None, size=SIZE, fps=FPS, t_max=None, progress=True, max_mb=MAX_MB, **kw):
    """Write one WebM movie of ``codes`` (one code: that run; two: overlaid) to ``path``; every
    shared vorticity frame (up to ``t_max`` s) is one movie frame. OpenCV offers no bitrate
    or quality setting for VP9, so when the file comes out larger than ``max_mb`` MB it is
    rendered again at a smaller frame size (at most twice). Returns the path."""
    runs = [load(c, root) for c in codes]
    times = frame_times(runs)
    if t_max is not None:
        times = times[times <= t_max + 1e-9]
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    w, h = size
    for attempt in range(3):
        info = _write(path, Renderer(runs, codes, times, (w, h), **kw), times, fps, progress)
        mb = info["bytes"] / 1e6
        if max_mb is None or mb <= max_mb or attempt == 2:
            break
        # bytes per frame grew about as (pixels)^0.57 here: shrink the sides accordingly, with margin
        f = 0.95 * (max_mb / mb) ** (1 / (2 * 0.57))
        w, h = 2 * int(w * f / 2), 2 * int(h * f / 2)
    if max_mb is not None and mb > max_mb:
        import warnings
        warnings.warn(f"{path}: {mb:.2f} MB, more than {max_mb:g} MB even at {w}×{h}")
    return path


def movie_name(tag, codes):
    return f"{tag}_{'_'.join(parse_code(c).path_name for c in codes)}.webm"


def make_movies(out_dir, root=None, movies=MOVIES, **kw):
    """Movies S1 (000S), S2 (VLWσ) and S3 (both overlaid) under ``out_dir``: the written paths."""
    return [make_movie(os.path.join(out_dir, movie_name(tag, codes)), codes, root, **kw) for tag, codes in movies]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default=os.path.join(_common.HERE, "out", "movies"), help="folder of the movies")
    p.add_argument("--root", default=None, help="data root (default: $LAMPREYIB_DATA or figures/data/paper)")
    a = p.parse_args()
    for path in make_movies(a.out, a.root):
        info = check_video(path)
        print(f"{path}: {info['frames']} frames at {info['fps']:g} fps, {info['bytes'] / 1e6:.2f} MB")


if __name__ == "__main__":
    main()

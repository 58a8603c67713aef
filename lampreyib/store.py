"""The one run format: HDF5 files that h5py (or any HDF5 reader) opens without lampreyib.

A run directory holds
    config.json        the exact configuration of the run
    chunks/NNNNN.h5    output written at each checkpoint (frames since the previous one)
    checkpoint.npz     the complete state at the last checkpoint (for --resume)
    failed.json        where the run blew up: the error, t, step (the checkpoint before it kept)
    run.h5             when the run has finished: every chunk concatenated, plus provenance

Inside an HDF5 file each output group (``nodes``, ``muscle``, ``vorticity``, ``energy`` …)
holds datasets whose first axis is the frame, and a dataset ``t`` with the frame times.
Root attributes: ``config`` (JSON), ``provenance`` (JSON: git commit, configuration hash,
wall time, machine) and ``checksum`` (SHA-256 of every dataset and the other attributes,
:func:`checksum`), verified whenever lampreyib reads the file (files written before it
existed have none and are read unchecked). Every file is written to a temporary name in its
own folder, flushed to disk and renamed, so a run killed at any moment, or a full disk,
leaves only complete files and no temporary ones.
"""
from __future__ import annotations

import glob
import hashlib
import json
import os
import platform
import subprocess
import time
from pathlib import Path

import numpy as np

from .errors import LampreyError

CHUNK_DIR = "chunks"
RUN_FILE = "run.h5"
CONFIG_FILE = "config.json"
CHECKPOINT_FILE = "checkpoint.npz"
FAILED_FILE = "failed.json"    #: why a run stopped for good (a blow-up): error, t, step


def _h5py():
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover
        raise LampreyError("h5py is needed to write or read runs (pip install h5py)") from exc
    return h5py


#: what to do about a damaged chunk file (the frames between two checkpoints are lost with it)
CHUNK_ADVICE = ("the frames it held cannot be recovered: start the run again with `lampreyib run CODE --out DIR "
                "--restart` (it discards the partial output)")
#: what to do about a damaged final record
RUN_ADVICE = ("restore it from a copy, or run it again with `lampreyib run CODE --out DIR --restart "
              "--discard-finished`")


def tmp_name(path):
    """The temporary name :func:`atomic_write` writes ``path`` under (same folder, hidden)."""
    path = Path(path)
    return path.with_name(f".{path.name}.tmp{os.getpid()}")


def stale_tmp_files(folder):
    """Temporary files that :func:`atomic_write` left in ``folder`` when its process was killed."""
    return sorted(glob.glob(str(Path(folder) / ".*.tmp[0-9]*")))


def atomic_write(path, writer):
    """Call ``writer(tmp_path)`` and move the finished file to ``path`` (fsync + rename). On any
    failure (a full disk included) the temporary file is removed and ``path`` is untouched."""
    path = Path(path)
    tmp = tmp_name(path)
    try:
        writer(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    finally:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass


def checksum(d, attrs=None):
    """SHA-256 (hex) of a mapping of arrays (nested one level, {group: {name: array}}, or flat),
    keys sorted, each array's dtype, shape and bytes; plus ``attrs`` ({name: value}, by str)."""
    h = hashlib.sha256()

    def arrays(prefix, m):
        for k in sorted(m):
            v = m[k]
            if isinstance(v, dict):
                h.update(f"group {prefix}{k}".encode())
                arrays(f"{prefix}{k}/", v)
                continue
            a = np.ascontiguousarray(v)
            h.update((prefix + k).encode())
            h.update(str(a.dtype).encode())
            h.update(str(a.shape).encode())
            h.update(a.tobytes())

    arrays("", d)
    for k in sorted(attrs or {}):
        h.update(f"attr {k}={attrs[k]}".encode())
    return h.hexdigest()


def _stored_attr(v):
    """An attribute as write_h5 stores it: numbers and strings as they are, the rest as JSON."""
    return v if isinstance(v, (int, float, str)) else json.dumps(v)


def write_json(path, obj, indent=1):
    """Write ``obj`` as JSON to ``path`` atomically (:func:`atomic_write`)."""
    def writer(tmp):
        with open(tmp, "w") as fh:
            json.dump(obj, fh, indent=indent)

    atomic_write(path, writer)


def data_root(root=None) -> str:
    """Folder of stored swimmer runs that the figures, the book and the studies read: ``root``
    if given, else $LAMPREYIB_DATA, else the committed paper-profile results figures/data/paper."""
    if root is not None:
        return str(root)
    return os.environ.get("LAMPREYIB_DATA", str(Path(__file__).resolve().parent.parent / "figures" / "data" / "paper"))


def code_dir(code, root=None) -> str:
    """The run folder of one swimmer code under the data root (σ written as s)."""
    from .codes import parse_code

    return os.path.join(data_root(root), parse_code(code).path_name)


def config_hash(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def git_commit(repo=None, paths=None):
    """(commit, dirty) of the source tree lampreyib runs from, or (None, None). ``dirty`` tells
    whether tracked files (only ``paths``, relative to the tree, if given) have uncommitted changes."""
    repo = repo or Path(__file__).resolve().parent.parent
    try:
        c = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True,
                           timeout=10)
        if c.returncode != 0:
            return None, None
        d = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no", "--"]
                           + list(paths or []), capture_output=True, text=True, timeout=10)
        return c.stdout.strip(), bool(d.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        return None, None


def machine():
    info = {"node": platform.node(), "machine": platform.machine(), "processor": platform.processor(),
            "cpus": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__}
    try:
        import pyfftw

        info["pyfftw"] = pyfftw.__version__
    except ImportError:
        pass
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


def provenance(config, wall_s, extra=None):
    # dirty: uncommitted changes to the code that runs (the package, the kernels, the build)
    commit, dirty = git_commit(paths=["lampreyib", "ext", "setup.py"])
    from . import __version__

    # package: the directory the code was imported from, whose repository git_commit names (an
    # editable install imports its own tree, not a clone's, unless the clone is on PYTHONPATH)
    p = {"lampreyib": __version__, "package": str(Path(__file__).resolve().parent),
         "git_commit": commit, "git_dirty": dirty, "config_hash": config_hash(config),
         "wall_s": float(wall_s), "machine": machine(),
         "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    if extra:
        p.update(extra)
    return p


def write_h5(path, groups, attrs=None, compress=True):
    """Write {group: {name: array}} (+ root attributes, JSON-encoded when not scalars, and the
    ``checksum`` of it all) atomically. The file is made in memory and written with one plain
    write, so that a full disk is an OSError here (HDF5 itself may crash writing to one)."""
    import io

    h5py = _h5py()
    groups = {g: {k: np.asarray(a) for k, a in dsets.items()} for g, dsets in groups.items()}
    stored = {k: _stored_attr(v) for k, v in (attrs or {}).items()}
    if "checksum" in stored:
        raise LampreyError("write_h5: 'checksum' is the file's own attribute")
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        for g, dsets in groups.items():
            grp = f.require_group(g)
            for k, a in dsets.items():
                kw = {}
                if compress and a.size > 1024:
                    kw = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
                grp.create_dataset(k, data=a, **kw)
        for k, v in stored.items():
            f.attrs[k] = v
        f.attrs["checksum"] = checksum(groups, stored)

    def w(tmp):
        with open(tmp, "wb") as fh:
            fh.write(buf.getbuffer())

    atomic_write(path, w)


def read_h5(path, advice=None):
    """{group: {name: array}}, attrs of one file, its checksum verified where it has one. A file
    that cannot be read, or whose checksum does not match, is a LampreyError naming it, with
    ``advice`` (what to do) appended."""
    h5py = _h5py()
    out = {}
    tail = f"; {advice}" if advice else ""
    try:
        with h5py.File(path, "r") as f:
            for g in f:
                out[g] = {k: f[g][k][()] for k in f[g]}
            attrs = {k: f.attrs[k] for k in f.attrs}
    except FileNotFoundError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError) as exc:   # truncated, or damaged in HDF5's own structures
        raise LampreyError(f"{path} is corrupted and cannot be read ({type(exc).__name__}: {exc}){tail}") from None
    want = attrs.pop("checksum", None)
    if want is not None:
        want = want.decode() if isinstance(want, bytes) else str(want)
        if checksum(out, {k: (v.decode() if isinstance(v, bytes) else v) for k, v in attrs.items()}) != want:
            raise LampreyError(f"{path} is corrupted (checksum mismatch){tail}")
    return out, attrs


def chunk_path(run_dir, index):
    return Path(run_dir) / CHUNK_DIR / f"{index:05d}.h5"


def chunk_files(run_dir):
    return sorted(glob.glob(str(Path(run_dir) / CHUNK_DIR / "[0-9][0-9][0-9][0-9][0-9].h5")))


def concatenate(files, advice=CHUNK_ADVICE):
    groups = {}
    for fpath in files:
        g, _ = read_h5(fpath, advice)
        for name, dsets in g.items():
            tgt = groups.setdefault(name, {})
            for k, a in dsets.items():
                tgt.setdefault(k, []).append(a)
    return {g: {k: np.concatenate(v, axis=0) for k, v in d.items()} for g, d in groups.items()}


def read_config(path):
    """The configuration stored in a run directory's config.json, or a LampreyError that names
    the file and what to do when it is not readable JSON."""
    try:
        d = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LampreyError(f"{path} is corrupted ({type(exc).__name__}: {exc}); the run in {Path(path).parent} "
                           f"cannot be resumed: start it again with `lampreyib run CODE --out DIR --restart`") from None
    if not isinstance(d, dict):
        raise LampreyError(f"{path} is not a configuration (a JSON object); start the run again with "
                           f"`lampreyib run CODE --out DIR --restart`")
    return d


def read_failure(run_dir):
    """The record of failed.json ({error, t, nstep, ...}) of a run that blew up, or None."""
    p = Path(run_dir) / FAILED_FILE
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        return {"error": f"(its record {p} is unreadable: {type(exc).__name__})"}
    return d if isinstance(d, dict) else {"error": str(d)}


def failure_text(rec):
    """One line about a recorded failure (:func:`read_failure`)."""
    t, err = rec.get("t"), str(rec.get("error", "?"))
    known = isinstance(t, (int, float)) and not isinstance(t, bool)
    at = f" at t = {t:.6g} s" if known and "t = " not in err else ""   # a blow-up's message names its time
    return f"blew up{at}: {err}"


class Run:
    """A stored run, finished (run.h5) or in progress (chunks): ``run[group][name]`` arrays,
    ``run.config``, ``run.provenance``, ``run.finished``, ``run.failure`` (the record of a run
    that blew up, :func:`read_failure`, or None)."""

    def __init__(self, run_dir):
        self.dir = Path(run_dir)
        if not self.dir.is_dir():
            raise LampreyError(f"{run_dir} is not a run directory")
        final = self.dir / RUN_FILE
        self.failure = None if final.exists() else read_failure(self.dir)
        if final.exists():
            self.groups, attrs = read_h5(final, RUN_ADVICE)
            self.config = json.loads(attrs["config"])
            self.provenance = json.loads(attrs["provenance"])
            self.metadata = json.loads(attrs["metadata"]) if "metadata" in attrs else {}
            self.finished = True
        else:
            cfg = self.dir / CONFIG_FILE
            if not cfg.exists():
                raise LampreyError(f"{run_dir} holds no run (no {RUN_FILE} or {CONFIG_FILE})")
            self.config = read_config(cfg)
            self.groups = concatenate(chunk_files(self.dir))
            self.provenance = {}
            self.metadata = {}
            self.finished = False

    def __getitem__(self, group):
        try:
            return self.groups[group]
        except KeyError:
            raise LampreyError(f"run {self.dir} has no output group {group!r} "
                               f"(has: {', '.join(sorted(self.groups))})") from None

    def __contains__(self, group):
        return group in self.groups


#: the stretch of body (in grid spacings h) over which window_split pools the segments' work
POOL_H = 2.0


def pool_groups(side, s_muscle, h, pool_h=POOL_H):
    """Labels that group the muscle segments into consecutive stretches of ``pool_h`` grid
    spacings along each side (segments are about h/5 long, so 2h holds about ten)."""
    side = np.asarray(side)
    s_muscle = np.asarray(s_muscle, dtype=np.float64)
    lab = np.zeros(side.size, dtype=np.int64)
    base = 0
    for sd in np.unique(side):
        idx = np.flatnonzero(side == sd)
        k = np.floor((s_muscle[idx] - s_muscle[idx].min()) / (pool_h * h) + 1e-9).astype(np.int64)
        lab[idx] = base + k
        base += int(k.max()) + 1
    return lab


def run_pool_groups(static, metadata, pool_h=POOL_H):
    """:func:`pool_groups` of a run's muscle segments, from its static arrays and metadata (the
    grid spacing), or None where the static arrays lack the segments' sides and positions."""
    if "side" not in static or "s_muscle" not in static:
        return None
    return pool_groups(static["side"], static["s_muscle"], float(metadata.get("grid", {}).get("h", np.nan)), pool_h)


def has_step_parts_per_segment(energy):
    """Whether an energy group holds the per-step split per segment (cumulative, (samples,
    segments)), which :func:`window_split` needs: the current layout of full runs, not their
    compact form, nor the interim layout with ``W_pos_raw``."""
    return "W_pos_raw" not in energy and np.ndim(energy["W_pos"]) == 2


def window_split(W_pos, W_neg, groups=None):
    """The work split by sign over the sampling intervals and stretches of body instead of
    over time steps and single segments. From the cumulative per-step split per segment
    (arrays (samples, segments)): the exact net work of each segment in each interval between
    samples, summed over the segments of each group (``groups``: a label per segment, see
    :func:`pool_groups`; None: every segment alone), split into positive and negative parts,
    summed and accumulated. Returns the cumulative totals (W_pos_win, W_neg_win), 0 at the
    first sample, whose sum is the exact net work.

    Why: a muscle link is a fifth of a grid cell long, and neighbouring links exchange work
    back and forth at periods of a few to tens of milliseconds, a motion the grid does not
    resolve; split per step and per segment, that exchange adds to both parts. Over 10-ms
    intervals (the swimmer's energy rate, 100 Hz) and stretches of 2h it cancels: in a 10-s
    VLWσ run the positive work over 6-10 s falls from the per-step split's value by about half
    and stays there (a plateau) as the interval and the stretch grow (:func:`pooling_study`,
    stored with the compact runs and shown in the book, *Energetics and kinematics*). The work
    loop, 1 s long, is resolved to 1 %."""
    net = np.asarray(W_pos, dtype=np.float64) + np.asarray(W_neg, dtype=np.float64)
    d = np.diff(net, axis=0)
    if groups is not None:
        groups = np.asarray(groups)
        if groups.shape != (d.shape[1],):
            raise LampreyError(f"window_split: {groups.size} group labels for {d.shape[1]} segments")
        _, inv = np.unique(groups, return_inverse=True)
        pooled = np.zeros((d.shape[0], inv.max() + 1))
        np.add.at(pooled.T, inv, d.T)
        d = pooled
    zero = np.zeros(1)
    wp = np.concatenate([zero, np.cumsum(np.maximum(d, 0.0).sum(axis=1))])
    wn = np.concatenate([zero, np.cumsum(np.minimum(d, 0.0).sum(axis=1))])
    return wp, wn


def pooling_study(energy, static, h, t0, t1, intervals=(1, 2, 5), pools_h=(0.0, 0.5, 1.0, 2.0, 4.0)):
    """The positive work over [t0, t1] of :func:`window_split` for intervals of ``intervals``
    samples and stretches of ``pools_h`` grid spacings (0: single segments), from a run that
    stores the per-step split per segment. Returns {interval_samples, pool_h, W_pos (table
    [interval, pool]), W_pos_step (the per-step split), W_net (exact)}."""
    t = np.asarray(energy["t"])
    i0, i1 = int(np.argmin(np.abs(t - t0))), int(np.argmin(np.abs(t - t1)))
    Wp = np.asarray(energy["W_pos"], dtype=np.float64)[i0:i1 + 1]
    Wn = np.asarray(energy["W_neg"], dtype=np.float64)[i0:i1 + 1]
    tab = np.zeros((len(intervals), len(pools_h)))
    for a, k in enumerate(intervals):
        for b, ph in enumerate(pools_h):
            g = None if ph <= 0 else pool_groups(static["side"], static["s_muscle"], h, ph)
            tab[a, b] = window_split(Wp[::k], Wn[::k], g)[0][-1]
    return {"interval_samples": np.asarray(intervals), "pool_h": np.asarray(pools_h), "W_pos": tab,
            "W_pos_step": float((Wp[-1] - Wp[0]).sum()), "W_net": float((Wp[-1] + Wn[-1] - Wp[0] - Wn[0]).sum()),
            "window_s": np.array([t[i0], t[i1]])}


def work_splits(energy, total=False, groups=None):
    """The cumulative work of a run's ``energy`` group under its standard names: ``W_pos``,
    ``W_neg`` (split by sign at each step's link rate) and, where recorded, ``W_pos_mrate``,
    ``W_neg_mrate`` (split at the length rate the muscles see; totals over the segments), and
    ``W_pos_win``, ``W_neg_win`` (the exact net work split by sign over the sampling intervals
    and, with ``groups`` (:func:`pool_groups`), stretches of body, :func:`window_split`;
    totals; from runs that store the per-step split per segment, and from their compact
    form). With ``total`` the per-step split is summed over the segments too.

    Runs written from commit 44454d9 until the names changed (2026-12-14) hold the split at the
    muscles' rate as ``W_pos``/``W_neg`` and the per-step split as ``W_pos_raw``/``W_neg_raw``."""
    if "W_pos_raw" in energy:
        out = {"W_pos": energy["W_pos_raw"], "W_neg": energy["W_neg_raw"],
               "W_pos_mrate": energy["W_pos"], "W_neg_mrate": energy["W_neg"]}
        mrate_per_segment = True
    else:
        out = {"W_pos": energy["W_pos"], "W_neg": energy["W_neg"]}
        if "W_pos_mrate" in energy:
            out["W_pos_mrate"], out["W_neg_mrate"] = energy["W_pos_mrate"], energy["W_neg_mrate"]
        mrate_per_segment = False
    out = {k: np.asarray(v) for k, v in out.items()}
    if "W_pos_win" in energy:
        out["W_pos_win"], out["W_neg_win"] = np.asarray(energy["W_pos_win"]), np.asarray(energy["W_neg_win"])
    elif has_step_parts_per_segment(energy):
        out["W_pos_win"], out["W_neg_win"] = window_split(out["W_pos"], out["W_neg"], groups)
    if mrate_per_segment and out["W_pos_mrate"].ndim == 2:
        out["W_pos_mrate"], out["W_neg_mrate"] = out["W_pos_mrate"].sum(axis=1), out["W_neg_mrate"].sum(axis=1)
    if total:
        for k in ("W_pos", "W_neg"):
            if out[k].ndim == 2:
                out[k] = out[k].sum(axis=1)
    return out


def compact(run_dir, out_dir, midline_every=4, muscle_every=2, muscle_window=None, muscle_stride=1,
            vorticity=False, vorticity_coarsen=2, vorticity_step=0.05):
    """Write the compact form of a finished run (what the figures and the analysis need) to
    ``out_dir/run.h5``: the midline (every ``midline_every``-th node) at the node rate, the
    centre of mass and the total cumulative work at the energy rate, the muscle state of every
    ``muscle_every``-th segment at every ``muscle_stride``-th sample (optionally only for t in
    ``muscle_window``), the static arrays of those, the configuration, metadata and provenance.
    With ``vorticity`` the vorticity frames are kept too, averaged over blocks of
    ``vorticity_coarsen``² cells, rounded to multiples of ``vorticity_step`` (1/s) and stored
    as float16 (the far field becomes exact zeros, which compress well); ``metadata
    ["vorticity_h"]`` is their spacing. Readable by :class:`Run` and by
    :func:`lampreyib.analysis.analyze` like the full file.
    """
    target, source = Path(out_dir) / RUN_FILE, Path(run_dir) / RUN_FILE
    if Path(out_dir).resolve() == Path(run_dir).resolve() or \
            (target.exists() and source.exists() and os.path.samefile(target, source)):
        raise LampreyError(f"compact: {out_dir} is the run's own folder {run_dir}; the compact form would replace "
                           "the full run: choose another output folder")
    run = Run(run_dir)
    if not run.finished:
        raise LampreyError(f"{run_dir}: only a finished run can be compacted")
    st = run["static"]
    mid = np.asarray(st["midline"])
    keep_nodes = np.unique(np.r_[mid[::midline_every], mid[-1]])
    nodes = run["nodes"]
    g = {"nodes": {"t": nodes["t"], "X": nodes["X"][:, keep_nodes].astype(np.float32)}}
    e = run["energy"]
    g["energy"] = {"t": e["t"], "com": e["com"], "kinetic": e["kinetic"], "elastic": e["elastic"],
                   "muscle_power": e["muscle_power"]}
    g["energy"].update(work_splits(e, total=True, groups=run_pool_groups(st, run.metadata)))
    if has_step_parts_per_segment(e):   # the pooling study needs the per-step parts per segment
        from .analysis import analysis_window

        try:
            w0, w1 = analysis_window(float(e["t"][-1]), float(run.config["activation"]["period"]))
            g["work_pooling"] = pooling_study(e, st, float(run.metadata["grid"]["h"]), w0, w1)
        except LampreyError:
            pass   # too short to analyse
    m = run["muscle"]
    sel = np.ones(m["t"].shape, bool) if muscle_window is None else \
        (m["t"] >= muscle_window[0] - 1e-9) & (m["t"] <= muscle_window[1] + 1e-9)
    sel = np.flatnonzero(sel)[::max(1, int(muscle_stride))]
    seg = np.arange(0, m["Pc"].shape[1], muscle_every)
    g["muscle"] = {k: (v[sel][:, seg] if v.ndim == 2 else v[sel]) for k, v in m.items()}
    g["static"] = {"midline": np.arange(keep_nodes.size), "node_index": keep_nodes,
                   "muscle_index": seg, **{k: np.asarray(st[k])[seg] for k in ("s_muscle", "side", "taper", "L0")}}
    meta = dict(run.metadata)
    if vorticity and "vorticity" in run:
        w = np.asarray(run["vorticity"]["w"], dtype=np.float32)
        c = max(1, int(vorticity_coarsen))
        nf, ny, nx = w.shape
        w = w[:, : ny - ny % c, : nx - nx % c].reshape(nf, ny // c, c, nx // c, c).mean(axis=(2, 4))
        w = (np.round(w / vorticity_step) * vorticity_step).astype(np.float16)
        g["vorticity"] = {"t": run["vorticity"]["t"], "w": w}
        meta["vorticity_h"] = float(meta.get("grid", {}).get("h", 1.0)) * c
    prov = dict(run.provenance, compacted_from=str(run_dir), compact={
        "midline_every": midline_every, "muscle_every": muscle_every, "muscle_window": muscle_window,
        "muscle_stride": muscle_stride, "vorticity": bool(vorticity), "vorticity_coarsen": vorticity_coarsen,
        "vorticity_step": vorticity_step})
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    write_h5(Path(out_dir) / RUN_FILE, g, {"config": run.config, "provenance": prov, "metadata": meta})
    return Path(out_dir) / RUN_FILE

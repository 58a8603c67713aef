"""Kinematics of a swimmer from its midline (paper §2.5; the book's chapter "Energetics and kinematics").

All functions take sampled midlines ``Xm`` (frames, n, 2) at times ``t`` (frames,), head at
index 0, in any consistent length unit; results are returned in that unit (and in body
lengths where the name says ``_L``).

- swimming speed U of the (width-weighted) centre of mass, over whole cycles
- tail-beat amplitude A: distance between the extreme lateral tail-tip positions, lateral to
  the mean swimming direction and relative to the centre of mass, averaged over cycles
- body wavelength and wave speed, by tracking opposite-signed curvature peaks along the body
- neuromechanical phase lag 1 − V_mech / V_act, Re = U L / ν, St = f A / U
"""
import numpy as np

from .errors import LampreyError


def _check(t, X, name="Xm"):
    t = np.asarray(t, float)
    X = np.asarray(X, float)
    if X.ndim != 3 or X.shape[2] != 2:
        raise LampreyError(f"{name} must have shape (frames, nodes, 2), got {X.shape}")
    if t.shape != (X.shape[0],):
        raise LampreyError(f"t has {t.shape} entries, {name} has {X.shape[0]} frames")
    if t.size < 3 or np.any(np.diff(t) <= 0):
        raise LampreyError("t must increase, with at least three frames")
    if not np.all(np.isfinite(X)):
        raise LampreyError(f"{name} contains non-finite positions")
    return t, X


def window(t, t0, t1):
    sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    if sel.sum() < 3:
        raise LampreyError(f"fewer than three frames between t = {t0:g} and {t1:g} s")
    return sel


def centre_of_mass(X, weights=None):
    """(frames, 2) centre of mass of node positions X (frames, n, 2) with node weights (n,)."""
    X = np.asarray(X, float)
    if weights is None:
        return X.mean(axis=1)
    w = np.asarray(weights, float)
    if w.shape != (X.shape[1],) or np.any(w < 0) or w.sum() <= 0:
        raise LampreyError("weights must be non-negative, one per node, not all zero")
    return np.tensordot(w / w.sum(), X, axes=([0], [1]))


def speed(t, com, t0, t1):
    """Mean speed |Δcom| / Δt over [t0, t1] and the unit swimming direction."""
    t = np.asarray(t, float)
    sel = window(t, t0, t1)
    c, tt = np.asarray(com, float)[sel], t[sel]
    d = c[-1] - c[0]
    dist = float(np.hypot(*d))
    if dist == 0:
        raise LampreyError("the body did not move over the analysis window")
    return dist / float(tt[-1] - tt[0]), d / dist


def tail_amplitude(t, tail, com, direction, t0, t1, period=1.0):
    """Tail-beat amplitude: max − min of the tail tip's lateral excursion (normal to
    ``direction``, relative to the centre of mass), per cycle in [t0, t1], averaged."""
    t = np.asarray(t, float)
    n = np.array([-direction[1], direction[0]])
    lat = (np.asarray(tail, float) - np.asarray(com, float)) @ n
    return float(_cycle_excursion(t, lat, t0, t1, period))


def _cycle_excursion(t, lat, t0, t1, period):
    """max − min of the lateral excursions ``lat`` (frames, …) over each whole cycle of `period`
    in [t0, t1], averaged over the cycles (along the frames' axis)."""
    amps = []
    k = 0
    while t0 + (k + 1) * period <= t1 + 1e-9:
        sel = window(t, t0 + k * period, t0 + (k + 1) * period)
        amps.append(lat[sel].max(axis=0) - lat[sel].min(axis=0))
        k += 1
    if not amps:
        raise LampreyError(f"the window {t0:g}–{t1:g} s holds no whole cycle of {period:g} s")
    return np.mean(amps, axis=0)


def amplitude_envelope(t, Xm, t0, t1, com=None, direction=None, period=1.0):
    """The lateral amplitude envelope along the body: for every node of ``Xm`` (frames, n, 2),
    max − min of its lateral excursion (normal to ``direction``, relative to the centre of mass),
    per cycle in [t0, t1], averaged over the cycles, as :func:`tail_amplitude` does for the tail
    tip (so its last entry is the tail-beat amplitude A when the tail is the last node).

    Returns (s, A): each node's arclength as a fraction of the body's length (mean over the
    window's frames) and its peak-to-peak excursion (the unit of ``Xm``). ``com`` defaults to
    the mean node position, ``direction`` to the unit direction of the com's displacement over
    [t0, t1] (:func:`speed`)."""
    t, Xm = _check(t, Xm)
    com = centre_of_mass(Xm) if com is None else np.asarray(com, float)
    if direction is None:
        _, direction = speed(t, com, t0, t1)
    n = np.array([-direction[1], direction[0]])
    amp = _cycle_excursion(t, (Xm - com[:, None, :]) @ n, t0, t1, period)
    sel = window(t, t0, t1)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Xm[sel], axis=1), axis=2).mean(axis=0))])
    return arc / arc[-1], amp


def curvature(X, n=None, window=None):
    """Signed curvature κ (frames, m) and arclength s (frames, m) of polylines X (frames, k, 2).

    With ``n`` the line is first resampled at n points equally spaced in arclength, and with
    ``window`` (a length) the tangent angle θ(s) is smoothed by a Gaussian of standard deviation
    window/2 before κ = dθ/ds: node-scale noise (IB bodies carry many nodes per grid cell) would
    otherwise swamp the curvature. Without either, centred differences on the nodes.
    """
    X = np.asarray(X, float)
    seg = np.hypot(*np.moveaxis(np.diff(X, axis=1), -1, 0))
    s = np.concatenate([np.zeros((X.shape[0], 1)), np.cumsum(seg, axis=1)], axis=1)
    if n is not None:
        Xr = np.empty((X.shape[0], n, 2))
        sr = np.empty((X.shape[0], n))
        for f in range(X.shape[0]):
            sr[f] = np.linspace(0.0, s[f, -1], n)
            Xr[f, :, 0] = np.interp(sr[f], s[f], X[f, :, 0])
            Xr[f, :, 1] = np.interp(sr[f], s[f], X[f, :, 1])
        X, s = Xr, sr
    d = np.diff(X, axis=1)
    theta = np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=1)
    smid = 0.5 * (s[:, 1:] + s[:, :-1])
    if window is not None and n is not None:
        from scipy.ndimage import gaussian_filter1d

        ds = s[:, 1] - s[:, 0]
        # Gaussian of standard deviation window/2: it passes a body wave of wavelength 0.8 L
        # (97% at window = 0.1 L) and removes the node-scale kinks of an IB body entirely
        sig = 0.5 * window / float(np.mean(ds))
        # odd (point) reflection at the ends keeps a linear trend of θ, so that the curvature
        # near the ends is not pulled towards zero
        # (about the end value of a straight-line fit over the last σ, not the noisy end point)
        p = min(int(4 * sig) + 1, theta.shape[1] - 1)
        q = max(2, min(int(sig) + 1, theta.shape[1]))
        j = np.arange(q)
        a0 = np.polyfit(j, theta[:, :q].T, 1)
        a1 = np.polyfit(j, theta[:, -q:].T, 1)
        e0 = a0[1][:, None]
        e1 = (a1[0] * (q - 1) + a1[1])[:, None]
        ext = np.concatenate([2 * e0 - theta[:, p:0:-1], theta,
                              2 * e1 - theta[:, -2:-p - 2:-1]], axis=1)
        th_s = gaussian_filter1d(ext, sig, axis=1, mode="nearest")[:, p:p + theta.shape[1]]
        kappa = np.gradient(th_s, axis=1) / ds[:, None]
    else:
        kappa = np.gradient(theta, axis=1) / np.gradient(smid, axis=1)
    return kappa, smid


def curvature_peaks(kappa, s, smin, smax, min_rel=0.2):
    """Local extrema of κ(s) in smin < s < smax for one frame: (positions, signs).

    Extrema weaker than ``min_rel`` × max|κ| in the window are ignored."""
    sel = (s > smin) & (s < smax)
    k, ss = kappa[sel], s[sel]
    if k.size < 3:
        return np.zeros(0), np.zeros(0)
    thr = min_rel * np.max(np.abs(k))
    i = np.arange(1, k.size - 1)
    mx = (k[i] > k[i - 1]) & (k[i] >= k[i + 1]) & (k[i] > thr)
    mn = (k[i] < k[i - 1]) & (k[i] <= k[i + 1]) & (k[i] < -thr)
    idx = i[mx | mn]
    # parabolic refinement of each extremum's position
    pos = []
    for j in idx:
        a, b, c = k[j - 1], k[j], k[j + 1]
        den = a - 2 * b + c
        off = 0.5 * (a - c) / den if den != 0 else 0.0
        pos.append(ss[j] + off * (ss[j + 1] - ss[j - 1]) / 2)
    return np.array(pos), np.sign(k[idx])


def peak_tracks(t, peaks, reach):
    """Link each frame's curvature extrema into tracks: (sign, times, positions) per track.

    ``peaks`` holds one (positions, signs) pair per frame (see :func:`curvature_peaks`). From
    frame to frame, each open track takes the nearest unused extremum of its sign within
    ``reach`` (a length) of its last position, nearest pairs first; a track that finds none
    ends, and an extremum that no track takes starts a new one. Extrema of the same sign lie
    about a wavelength apart, so a reach well below that is unambiguous as long as an extremum
    moves less than ``reach`` between frames."""
    done, open_ = [], []
    for f, (pos, sg) in enumerate(peaks):
        pos, sg = np.asarray(pos, float), np.asarray(sg)
        pairs = sorted((abs(pos[j] - tr[2][-1]), i, j) for i, tr in enumerate(open_)
                       for j in range(pos.size) if sg[j] == tr[0] and abs(pos[j] - tr[2][-1]) <= reach)
        took, used = {}, set()
        for _, i, j in pairs:
            if i not in took and j not in used:
                took[i] = j
                used.add(j)
        nxt = []
        for i, tr in enumerate(open_):
            if i in took:
                tr[1].append(float(t[f]))
                tr[2].append(float(pos[took[i]]))
                nxt.append(tr)
            else:
                done.append(tr)
        nxt += [[sg[j], [float(t[f])], [float(pos[j])]] for j in range(pos.size) if j not in used]
        open_ = nxt
    return [(g, np.array(ts), np.array(ss)) for g, ts, ss in done + open_]


def body_wave(t, Xm, length, t0, t1, smin=0.15, smax=0.95, n=641, smooth_L=0.1, method="tracks",
              min_span=0.3, reach_L=0.15, lag_s=0.1, min_rel=0.05, details=False):
    """Wavelength (length units) and wave speed (length/s) of the body's curvature wave.

    The midline is resampled at ``n`` points and its tangent angle smoothed over ``smooth_L``·L
    (see :func:`curvature`). Each frame's curvature extrema between smin·L and smax·L are
    located; the wavelength is twice the median distance between neighbouring extrema of
    opposite sign.

    The wave speed (``method="tracks"``, the default) follows each extremum along the body
    (:func:`peak_tracks`, with a reach of ``reach_L``·L between frames), fits a straight line
    s(t) by least squares to every track that travels at least ``min_span``·L, and averages
    the tracks' slopes weighted by their durations: the speed at which a crest runs down the
    body, from its whole passage. It does not depend on a time scale of its own nor on the frame
    rate; how far its settings move it on the stored runs is measured in the book's *Energetics
    and kinematics* chapter (``figures/_wave.py``). Flat-topped crests that show as two extrema
    of one sign are followed by the stronger one. ``min_rel``: extrema weaker than this fraction
    of the frame's largest |κ| between smin·L and smax·L are ignored (the tail's curvature sets
    that largest value, so a large fraction drops the young crests near the head). ``method="lag"`` is the estimator of lampreyib's
    first releases, kept for comparison: the median of each extremum's displacement from the
    nearest extremum of the same sign ``lag_s`` seconds earlier; on a swimmer, whose crests do
    not travel at one speed, it depends on ``lag_s``.

    With ``details=True`` the tracks used (sign, times, positions) and their slopes are returned
    as a third item (method "tracks" only).
    """
    t, Xm = _check(t, Xm)
    if method not in ("tracks", "lag"):
        raise LampreyError(f"method must be 'tracks' or 'lag', got {method!r}")
    sel = window(t, t0, t1)
    tt, X = t[sel], Xm[sel]
    kappa, s = curvature(X, n=n, window=smooth_L * length)
    halfs, speeds = [], []
    peaks = [curvature_peaks(kappa[f], s[f], smin * length, smax * length, min_rel=min_rel) for f in range(tt.size)]
    for pos, sg in peaks:
        for a in range(pos.size - 1):
            if sg[a] != sg[a + 1]:
                halfs.append(pos[a + 1] - pos[a])
    if method == "lag":
        lag = max(1, int(round(lag_s / float(np.median(np.diff(tt))))))
        for f, (pos, sg) in enumerate(peaks):
            if f >= lag:
                ppos, psg = peaks[f - lag]
                dtf = tt[f] - tt[f - lag]
                for p_, g_ in zip(pos, sg):
                    cand = ppos[(psg == g_) & (ppos <= p_ + 1e-12)]
                    if cand.size:
                        d = p_ - cand.max()
                        if d < 0.25 * length:  # the same peak, moved tailward by less than a quarter body
                            speeds.append(d / dtf)
        if not halfs or not speeds:
            raise LampreyError("no travelling curvature wave found on the body in the analysis window")
        return 2.0 * float(np.median(halfs)), float(np.median(speeds))
    # a crest whose top is flat can show as two extrema of its sign with no extremum of the other
    # sign between them; for tracking keep only the stronger, or the crest's track would hop
    # from one to the other and break
    single = []
    for f, (pos, sg) in enumerate(peaks):
        if pos.size < 2:
            single.append((pos, sg))
            continue
        mag = np.abs(np.interp(pos, s[f], kappa[f]))
        keep = []
        for j in range(pos.size):
            if keep and sg[j] == sg[keep[-1]]:
                if mag[j] > mag[keep[-1]]:
                    keep[-1] = j
            else:
                keep.append(j)
        single.append((pos[keep], sg[keep]))
    used, slopes, weights = [], [], []
    for g, ts, ss in peak_tracks(tt, single, reach_L * length):
        if ts.size >= 3 and ss.max() - ss.min() >= min_span * length:
            used.append((g, ts, ss))
            slopes.append(float(np.polyfit(ts, ss, 1)[0]))
            weights.append(float(ts[-1] - ts[0]))
    if not halfs or not slopes:
        raise LampreyError(
            f"no curvature crest travelled {min_span:g} L along the body in the analysis window "
            f"{t0:g}–{t1:g} s (no travelling wave, or frames too far apart for a reach of {reach_L:g} L)")
    c = float(np.dot(slopes, weights) / np.sum(weights))
    lam = 2.0 * float(np.median(halfs))
    if details:
        return lam, c, {"tracks": used, "slopes": np.array(slopes), "durations": np.array(weights)}
    return lam, c


def turning_angles(X):
    """Turning angle (rad) between consecutive segments of polylines X (..., n, 2): (..., n − 2).
    On an IB body its rms shows node-scale crumpling, which a smooth bend keeps near zero."""
    d = np.diff(np.asarray(X, float), axis=-2)
    return np.diff(np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=-1), axis=-1)


def centreline(X, static):
    """The body's centreline for its curvature wave: the midpoints of the left and right lateral
    nodes (frames, n + 1, 2) where ``static`` names them, else the stored midline nodes.

    On fine grids the IB body's spine of 2n + 1 nodes carries a crumple below the grid scale
    (its links keep their length, and the fluid does not see a mode shorter than a cell), which
    the curvature of the spine itself picks up; the two sides, held apart by the cross links,
    do not. Compact runs store every fourth spine node, which misses that crumple."""
    X = np.asarray(X, float)
    if "left" in static and "right" in static:
        return 0.5 * (X[:, np.asarray(static["left"]), :] + X[:, np.asarray(static["right"]), :])
    return X[:, np.asarray(static["midline"]), :]


def summary(t, Xm, length, t0, t1, frequency=1.0, nu=0.01, v_act=None, com=None, tail=None, wave_line=None):
    """All kinematic measures of the paper's §2.5 over [t0, t1] (lengths in the unit of Xm).

    Returns U, U_Ls, A, A_L, wavelength, wavelength_L, wave_speed, wave_speed_Ls, Re, St and,
    when ``v_act`` (the activation wave speed, length/s) is given, phase_lag. ``wave_line``
    (frames, k, 2): the line whose curvature wave gives the wavelength and wave speed (e.g.
    :func:`centreline`); default Xm.
    """
    t, Xm = _check(t, Xm)
    if com is None:
        com = centre_of_mass(Xm)
    if tail is None:
        tail = Xm[:, -1]
    U, d = speed(t, com, t0, t1)
    A = tail_amplitude(t, tail, com, d, t0, t1, 1.0 / frequency)
    lam, c = body_wave(t, Xm if wave_line is None else wave_line, length, t0, t1)
    out = {"U": U, "U_Ls": U / length, "A": A, "A_L": A / length, "wavelength": lam,
           "wavelength_L": lam / length, "wave_speed": c, "wave_speed_Ls": c / length,
           "Re": U * length / nu, "St": frequency * A / U, "direction": [float(d[0]), float(d[1])]}
    if v_act is not None:
        out["phase_lag"] = 1.0 - c / v_act
    return out

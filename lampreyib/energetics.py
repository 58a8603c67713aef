"""Energetics of a swimmer (paper §2.4, Eqs. 18-24; the book's chapter "Energetics and kinematics").

Per muscle segment i the mechanical power is W_i = −F_i·dL_i/dt (shortening under tension is
positive work). Over k steady cycles the metabolic energy is

    E = ∫ Σ_i (W_i⁺ + ω |W_i⁻|) dt,      ω = 0.2 by default,

P = E / (k T) is the mean metabolic power, and with the steady speed U and the body mass m_b
(in 2D: ρ × body area, per unit depth):

    CoT = P / (U m_b)            (erg cm⁻¹ g⁻¹; ×1e-4 for mJ cm⁻¹ g⁻¹; with f = 1 Hz, Eq. 22)
    P_drag = ½ ρ c U³            (c: body perimeter)
    C_P = P / P_drag.

Units are CGS throughout (dyn, cm, s, g; per unit depth in 2D).
"""
import numpy as np

from .errors import LampreyError

ERG_TO_MJ = 1e-4  # 1 erg = 1e-7 J = 1e-4 mJ


def _window(t, t0, t1):
    t = np.asarray(t, float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise LampreyError("t must be an increasing one-dimensional array with at least two entries")
    sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    if sel.sum() < 2:
        raise LampreyError(f"no samples between t = {t0:g} and {t1:g} s (samples span {t[0]:g}–{t[-1]:g} s)")
    return sel


def _trapz(y, t, axis=0):
    y = np.asarray(y, float)
    dt = np.diff(t)
    sl0 = [slice(None)] * y.ndim
    sl1 = [slice(None)] * y.ndim
    sl0[axis] = slice(1, None)
    sl1[axis] = slice(None, -1)
    shape = [1] * y.ndim
    shape[axis] = dt.size
    return np.sum(0.5 * (y[tuple(sl0)] + y[tuple(sl1)]) * dt.reshape(shape), axis=axis)


def segment_power(force, dLdt):
    """W_i = −F_i dL_i/dt for arrays (frames, segments): positive while shortening under tension."""
    force, dLdt = np.asarray(force, float), np.asarray(dLdt, float)
    if force.shape != dLdt.shape:
        raise LampreyError(f"force {force.shape} and dL/dt {dLdt.shape} must have the same shape")
    return -force * dLdt


def work(t, force, dLdt, t0, t1, omega=0.2):
    """Positive, negative and metabolic work (erg per unit depth) over [t0, t1].

    Returns a dict with W_pos, W_neg (≤ 0), E = W_pos + ω|W_neg|, and per-segment W_pos_i, W_neg_i.
    """
    if not np.isfinite(omega) or omega < 0:
        raise LampreyError(f"omega must be >= 0, got {omega}")
    sel = _window(t, t0, t1)
    P = segment_power(force, dLdt)[sel]
    tt = np.asarray(t, float)[sel]
    wp = _trapz(np.maximum(P, 0), tt)
    wn = _trapz(np.minimum(P, 0), tt)
    return {"W_pos": float(wp.sum()), "W_neg": float(wn.sum()), "E": float(wp.sum() + omega * abs(wn.sum())),
            "W_pos_i": wp, "W_neg_i": wn, "duration": float(tt[-1] - tt[0]), "omega": float(omega)}


def cost_of_transport(t, force, dLdt, U, body_mass, perimeter, t0, t1, omega=0.2, rho=1.0):
    """Metabolic power P (erg/s), CoT (mJ cm⁻¹ g⁻¹), P_drag (erg/s) and C_P over [t0, t1]."""
    if not (U > 0 and np.isfinite(U)):
        raise LampreyError(f"the swimming speed must be positive to define a cost of transport, got {U}")
    if not (body_mass > 0 and perimeter > 0):
        raise LampreyError("body mass and perimeter must be positive")
    w = work(t, force, dLdt, t0, t1, omega)
    P = w["E"] / w["duration"]
    p_drag = 0.5 * rho * perimeter * U ** 3
    return {"P": P, "CoT": P / (U * body_mass) * ERG_TO_MJ, "P_drag": p_drag, "CP": P / p_drag,
            "W_pos": w["W_pos"], "W_neg": w["W_neg"], "E": w["E"], "omega": w["omega"]}

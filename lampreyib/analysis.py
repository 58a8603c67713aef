"""Analysis of a stored swimmer run: kinematics (§2.5) and energetics (§2.4) over the steady
cycles, read through :mod:`lampreyib.store` only (no simulation code is imported)."""
from __future__ import annotations

import math

import numpy as np

from . import energetics as en
from . import kinematics as kin
from .errors import LampreyError, check_number
from .store import Run, failure_text, has_step_parts_per_segment, run_pool_groups, work_splits


def spine_turns(run):
    """(t, rms, max) per stored frame of a run (a folder or a :class:`lampreyib.store.Run`): the
    turning angle (rad) between consecutive segments of its stored spine nodes (every fourth in
    a compact run; :func:`lampreyib.kinematics.turning_angles`). A smooth swimming body keeps the
    rms near 0.02 rad at the compact runs' spacing; a buckled spine raises it."""
    r = run if isinstance(run, Run) else Run(run)
    n = r["nodes"]
    turn = kin.turning_angles(np.asarray(n["X"])[:, np.asarray(r["static"]["midline"]), :])
    return np.asarray(n["t"]), np.sqrt(np.mean(turn ** 2, axis=1)), np.abs(turn).max(axis=1)


def analysis_window(t_end, period=1.0, skip_cycles=6):
    """[t0, t1]: after ``skip_cycles`` tail beats (the paper: 6), or from the middle of shorter
    runs, to the last whole cycle."""
    t1 = math.floor(t_end / period + 1e-9) * period
    t0 = skip_cycles * period
    if t1 - t0 < period - 1e-9:   # too short for the paper's start-up: its second half
        t0 = math.floor(0.5 * t1 / period) * period
    if t1 - t0 < period - 1e-9:
        raise LampreyError(f"run too short to analyse: need at least one whole cycle after the start-up "
                           f"(t_end = {t_end:g} s, period {period:g} s)")
    return t0, t1


def analyze(run_dir, omega=0.2, skip_cycles=6, t0=None, t1=None):
    """The numbers of ``lampreyib analyze``: U_Ls, A_L, St, Re, wavelength_L, wave_speed_Ls,
    phase_lag, CoT (mJ cm⁻¹ g⁻¹), CP, plus sim_time_s and wall_s from the provenance. ``omega``,
    the cost of negative work relative to positive work, is in [0, 1] (0: free; 1: as costly)."""
    omega = check_number("analysis", "omega", omega, allow_zero=True)
    if omega > 1:
        raise LampreyError(f"analysis omega = {omega!r}; expected a number in [0, 1] (the cost of negative work "
                           "relative to positive work)")
    run, tn, Xm, com_n, t0, t1 = _steady_midline(run_dir, skip_cycles, t0, t1)
    t_end = float(tn[-1])
    cfg = run.config
    meta = run.metadata
    period = cfg["activation"]["period"]
    f = 1.0 / period
    L = meta["length"]
    nodes, energy = run["nodes"], run["energy"]
    static = run["static"]
    te = energy["t"]
    nu = cfg["fluid"]["mu"] / cfg["fluid"]["rho"]
    v_act = cfg["activation"]["v_act_Ls"] * L
    # the body wave from the centreline between the two sides where the run stores them (see
    # kinematics.centreline: the spine's own nodes crumple below the grid scale on fine grids)
    k = kin.summary(tn, Xm, L, t0, t1, frequency=f, nu=nu, v_act=v_act, com=com_n, tail=Xm[:, -1],
                    wave_line=kin.centreline(nodes["X"], static))
    # energetics from the cumulative work per segment (exact, integrated every step)
    i0, i1 = int(np.argmin(np.abs(te - t0))), int(np.argmin(np.abs(te - t1)))
    # the stretches of body over which the windowed split pools the work (used only by runs
    # that store the per-step parts per segment; compact runs carry the split already)
    groups = run_pool_groups(static, meta) if has_step_parts_per_segment(energy) else None
    ws = work_splits(energy, groups=groups)
    dWp = np.sum(ws["W_pos"][i1] - ws["W_pos"][i0])
    dWn = np.sum(ws["W_neg"][i1] - ws["W_neg"][i0])
    dur = float(te[i1] - te[i0])
    E = float(dWp + omega * abs(dWn))
    P = E / dur
    U = k["U"]
    mass, perim, rho = meta["mass"], meta["perimeter"], cfg["fluid"]["rho"]
    p_drag = 0.5 * rho * perim * U ** 3
    out = {"code": cfg["code"], "profile": cfg.get("profile"), "window_s": [t0, t1],
           "U_Ls": k["U_Ls"], "A_L": k["A_L"], "St": k["St"], "Re": k["Re"],
           "wavelength_L": k["wavelength_L"], "wave_speed_Ls": k["wave_speed_Ls"], "phase_lag": k["phase_lag"],
           "CoT": P / (U * mass) * en.ERG_TO_MJ, "CP": P / p_drag, "P_erg_s": P, "omega": omega,
           "W_pos": float(dWp), "W_neg": float(dWn),
           **_split(ws, "mrate", i0, i1, omega, dur, U, mass),
           **_split(ws, "win", i0, i1, omega, dur, U, mass),
           "sim_time_s": run.provenance.get("sim_time_s", t_end), "wall_s": run.provenance.get("wall_s")}
    return out


def envelope(run_dir, skip_cycles=6, t0=None, t1=None):
    """The amplitude envelope of a stored run over the window of :func:`analyze`: (s, A_L), each
    stored midline node's arclength as a fraction of the body's length and its peak-to-peak lateral
    excursion in body lengths, about the width-weighted centre of mass and normal to the swimming
    direction (:func:`lampreyib.kinematics.amplitude_envelope`). Its last entry is the run's
    ``A_L``."""
    run, tn, Xm, com, t0, t1 = _steady_midline(run_dir, skip_cycles, t0, t1)
    s, A = kin.amplitude_envelope(tn, Xm, t0, t1, com=com, period=run.config["activation"]["period"])
    return s, A / run.metadata["length"]


def _steady_midline(run_dir, skip_cycles, t0, t1):
    """What :func:`analyze` and :func:`envelope` read of a finished run: (run, frame times, stored
    midline nodes, the width-weighted centre of mass at those frames, t0, t1), with [t0, t1] the
    analysis window unless given."""
    run = Run(run_dir)
    if run.failure is not None:
        raise LampreyError(f"{run_dir}: the run {failure_text(run.failure)}; there is no finished run to analyse")
    if not run.metadata:
        raise LampreyError(f"{run_dir}: the run has not finished (no run.h5); analyse it when it is done")
    nodes, energy = run["nodes"], run["energy"]
    tn = nodes["t"]
    w0, w1 = analysis_window(float(tn[-1]), run.config["activation"]["period"], skip_cycles)
    t0 = w0 if t0 is None else t0
    t1 = w1 if t1 is None else t1
    Xm = nodes["X"][:, run["static"]["midline"], :]
    # the width-weighted centre of mass, recorded by the swimmer at the energy rate
    te = energy["t"]
    com = np.column_stack([np.interp(tn, te, energy["com"][:, 0]), np.interp(tn, te, energy["com"][:, 1])])
    return run, tn, Xm, com, t0, t1


def _split(ws, name, i0, i1, omega, dur, U, mass):
    """W_pos_<name>, W_neg_<name> and the CoT they give (CoT_<name>), where the run has that
    split: 'mrate', the split at the length rate the muscles see (see
    :meth:`lampreyib.swimmer.Swimmer._forces`); 'win', the exact net work split by sign
    over the 10-ms sampling intervals and 2h stretches of body (:func:`lampreyib.store.window_split`)."""
    if f"W_pos_{name}" not in ws:
        return {}
    wp = float(ws[f"W_pos_{name}"][i1] - ws[f"W_pos_{name}"][i0])
    wn = float(ws[f"W_neg_{name}"][i1] - ws[f"W_neg_{name}"][i0])
    return {f"W_pos_{name}": wp, f"W_neg_{name}": wn,
            f"CoT_{name}": (wp + omega * abs(wn)) / dur / (U * mass) * en.ERG_TO_MJ}

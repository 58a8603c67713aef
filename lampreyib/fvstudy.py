r"""How the shape of the force–velocity curve changes the cost of transport: an open-loop
estimate (the study the paper names as future work, §4.1), and the sensitivity of the cost
of transport to the cost ω of negative work.

Method (open loop: the kinematics are held fixed)
    A stored swimmer run holds the length L_i(t)/L0_i of every stored muscle segment (every
    4th in the compact form) at its sample rate. These length trajectories are replayed
    through :class:`lampreyib.muscle.MuscleBank` with modified force–velocity parameters: the
    slopes αm (shortening) and αp (lengthening) of α(vc) and its upper clip αmax (the kernel's
    α is piecewise linear and clipped, Eqs. 5 and 7; it has no curved Hill-type form, so only
    these parameters are varied). The replay is what the swimmer does each step, minus the
    body and the fluid:

    - L(t) is a cubic spline through the samples, evaluated every dt (the run's time step,
      forward Euler like the kernel); the true rate dL/dt is the spline's derivative;
    - the rate the muscles see is regularised as in the swimmer (``numerics``): smoothed along
      each side with a Gaussian of standard deviation ``muscle_rate_smooth_h``·h (over the
      stored segments only) and low-pass filtered in time with ``muscle_rate_filter_s``;
    - the stimulus is rebuilt from the run's activation wave (:mod:`lampreyib.activation`) and
      checked against the stored ``muscle/stim``;
    - F_i = Fmax·taper_i·Pc_i (times the start-up ramp, if the run had one), and the work of
      segment i is −F_i·dL_i/dt with the spline's rate, split by sign at every step. The
      spline through the samples carries none of the grid-scale jitter of the body's raw rate,
      so this split is close to the swimmer's, which is taken at the rate the muscles see.

    Over the analysis window (the whole steady cycles of :func:`lampreyib.analysis.analysis_window`)
    each variant gives W+, W−, the metabolic energy E = ∫(W+ + ω|W−|) dt (paper §2.4, Eqs. 19–21), scaled
    from the stored segments to the whole body by n_muscles/n_stored, and a CoT estimate
    E/(duration·U·m_b) with the run's measured speed U and body mass m_b. Because the body does
    not respond to the changed forces, this is the cost of producing the *same* movement with a
    different muscle, not the cost of the movement that muscle would produce: the estimate is
    only meaningful near the run's own parameters.

    Start: when the stored muscle samples reach back to t = 0 the replay starts there from the
    rest state, like the run. Otherwise it starts ``warmup_cycles`` before the window from rest
    (or, if the samples begin at the window, from rest with the first stored cycle replayed
    ``warmup_cycles`` times first).

Consistency check (:func:`replay`, ``consistency``): replayed with the run's own parameters,
the muscle must reproduce the run's stored force and its W+ and W− computed from the stored
``muscle/force`` and ``muscle/L`` (−F·ΔL between samples). It cannot be exact: the run's
muscles saw the rate of the moving body at every step (and smoothed over all segments, not
only the stored ones), the replay a spline through 50-Hz samples.

ω sensitivity (:func:`omega_sensitivity`): CoT(ω) for every stored code from its exact
cumulative W+ and W− (integrated every step by the swimmer) over the analysis window;
linear in ω and equal to :func:`lampreyib.analysis.analyze`'s CoT at ω = 0.2.
"""
from __future__ import annotations

import math
import os

import numpy as np

from . import energetics as en
from .activation import ActivationWave
from .analysis import analysis_window, analyze
from .body import BodyConfig
from .codes import ALL, parse_code
from .errors import LampreyError
from .muscle import TABLE1, MuscleBank
from .store import Run, code_dir, work_splits

#: The force–velocity variants of the study: name, parameter changes relative to the run's own
#: parameters (factors for alpha_m and alpha_p, values for alpha_max), optional code override.
VARIANTS = [{"name": "run's own (Table 1)", "scale": {}}]
for _fm in (0.5, 1.0, 2.0):
    for _fp in (0.5, 1.0, 2.0):
        if (_fm, _fp) != (1.0, 1.0):
            VARIANTS.append({"name": f"αm ×{_fm:g}, αp ×{_fp:g}", "scale": {"alpha_m": _fm, "alpha_p": _fp}})
for _amax in (1.0, 1.4, 2.2):
    VARIANTS.append({"name": f"αmax = {_amax:g}", "set": {"alpha_max": _amax}})
VARIANTS.append({"name": "no velocity dependence (α ≡ 1)", "no_V": True})


run_dir = code_dir   # the run folder of a code under the data root (lampreyib.store)


def variant_params(base, variant):
    """(MuscleParams, code override or None) of a variant dict relative to ``base``."""
    ch = {k: getattr(base, k) * f for k, f in variant.get("scale", {}).items()}
    ch.update(variant.get("set", {}))
    return base.replace(**ch), variant.get("no_V", False)


class Replay:
    """The inputs of the open-loop replay of one stored run (see the module docstring)."""

    def __init__(self, run, omega=0.2, warmup_cycles=2, t0=None, t1=None):
        if isinstance(run, (str, os.PathLike)):
            run = Run(run)
        self.run = run
        cfg, meta = run.config, run.metadata
        if not meta:
            raise LampreyError(f"{run.dir}: the run has not finished")
        m = run["muscle"]
        st = run["static"]
        self.code = parse_code(cfg["code"])
        self.params = TABLE1.replace(**cfg.get("muscle", {}))
        self.tm = np.asarray(m["t"], float)
        self.Ls = np.asarray(m["L"], float)
        self.Fs = np.asarray(m["force"], float)
        self.stim_s = np.asarray(m["stim"], float) if "stim" in m else None
        self.L0 = np.asarray(st["L0"], float)
        self.taper = np.asarray(st["taper"], float)
        self.s = np.asarray(st["s_muscle"], float)
        self.side = np.asarray(st["side"], int)
        self.n = self.Ls.shape[1]
        self.n_muscles = int(meta["n_muscles"])
        ac, num = cfg["activation"], cfg["numerics"]
        self.period = float(ac["period"])
        from .activation import fmax_of

        self.Fmax = fmax_of(cfg, meta)
        self.ramp = float(ac.get("ramp_cycles", 0.0)) * self.period
        self.dt = float(meta.get("dt", num["dt"]))
        self.tau = float(num.get("muscle_rate_filter_s", 0.0))
        self.sig = float(num.get("muscle_rate_smooth_h", 0.0)) * float(meta["grid"]["h"])
        self.length, self.mass = float(meta["length"]), float(meta["mass"])
        self.omega = omega
        passive = BodyConfig(**cfg.get("body", {})).head_passive
        self.wave = ActivationWave(length=self.length, period=self.period, duty=ac["duty"],
                                   vact=ac["v_act_Ls"], passive=passive)
        w0, w1 = analysis_window(float(run["nodes"]["t"][-1]), self.period)
        self.t0 = w0 if t0 is None else t0
        self.t1 = w1 if t1 is None else t1
        if self.tm[0] > self.t0 + 1e-9 or self.tm[-1] < self.t1 - 1e-9:
            # the stored muscle samples may cover less than the run (compact form): whole cycles of them
            a = math.ceil(self.tm[0] / self.period - 1e-9) * self.period
            b = math.floor(self.tm[-1] / self.period + 1e-9) * self.period
            self.t0, self.t1 = max(self.t0, a), min(self.t1, b)
            if self.t1 - self.t0 < self.period - 1e-9:
                raise LampreyError(f"{run.dir}: the stored muscle samples ({self.tm[0]:g}–{self.tm[-1]:g} s) hold "
                                   "no whole cycle of the analysis window")
        self.start = max(self.tm[0], self.t0 - warmup_cycles * self.period)
        self.exact_start = self.tm[0] < 1e-9
        self.cyclic_warmup = 0 if (self.exact_start or self.start < self.t0 - 1e-9) else warmup_cycles
        from scipy.interpolate import CubicSpline
        self.spline = CubicSpline(self.tm, self.Ls, axis=0)
        self.dspline = self.spline.derivative()
        self.S = self._smoothing()

    def _smoothing(self):
        if self.sig <= 0:
            return None
        S = np.zeros((self.n, self.n))
        for sd in np.unique(self.side):
            idx = np.flatnonzero(self.side == sd)
            d = self.s[idx][:, None] - self.s[idx][None, :]
            w = np.exp(-0.5 * (d / self.sig) ** 2)
            S[np.ix_(idx, idx)] = w / w.sum(axis=1, keepdims=True)
        return S

    def stimulus(self, t):
        """(len(t), n) stimulus of the stored segments at times t (Eq. A1 of lampreyib.activation)."""
        t = np.asarray(t, float)[:, None]
        w = self.wave
        u = (w.phase(t, self.s[None, :], self.side[None, :]) < w.duty)
        u &= (self.s >= w.passive * w.length)[None, :]
        u &= t >= w.onset(self.s, self.side, 0)[None, :]
        return u.astype(np.float64)

    def stimulus_mismatch(self):
        """Fraction of the stored stimulus samples that the rebuilt wave gets wrong (switching
        instants that fall within a step of a sample are counted as wrong)."""
        if self.stim_s is None:
            return None
        return float(np.mean(self.stimulus(self.tm) != self.stim_s))

    def blocks(self, block=2000):
        """Yield (t, L, V_true, V_muscle, u, record) per block of steps: the cyclic warm-up first
        (record False), then start … t1."""
        from scipy.signal import lfilter
        a = self.dt / self.tau if self.tau > 0 else 1.0
        zi = np.zeros((1, self.n))
        segs = []
        for _ in range(self.cyclic_warmup):
            segs.append((self.start, self.start + self.period, False))
        segs.append((self.start, self.t1, True))
        for ta, tb, rec in segs:
            nst = int(round((tb - ta) / self.dt))
            for k0 in range(0, nst, block):
                k = np.arange(k0, min(nst, k0 + block))
                t = ta + k * self.dt
                L = self.spline(t)
                V = self.dspline(t)
                Vm = V if self.S is None else V @ self.S.T
                if self.tau > 0:
                    Vm, zi = lfilter([a], [1.0, a - 1.0], Vm, axis=0, zi=zi)
                yield t, np.ascontiguousarray(L), V, np.ascontiguousarray(Vm), self.stimulus(t), rec

    def integrate(self, params=None, no_V=False, record_force=False):
        """Replay with ``params`` (default: the run's own); returns a dict with the window's
        W_pos, W_neg per stored segment (erg per unit depth), E, and optionally the force at
        the stored sample times inside the window."""
        p = self.params if params is None else params
        code = self.code
        if no_V:
            code = parse_code("0" + code.name[1:])
        bank = MuscleBank(self.n, code.name, p)
        scale = self.Fmax * self.taper
        wp, wn = np.zeros(self.n), np.zeros(self.n)
        sample_t = self.tm[(self.tm >= self.t0 - 1e-9) & (self.tm <= self.t1 + 1e-9)]
        F_at = np.full((sample_t.size, self.n), np.nan) if record_force else None
        for t, L, V, Vm, u, rec in self.blocks():
            for j in range(t.size):
                Pc = bank.step(L[j], Vm[j], u[j], self.dt)
                if not rec:
                    continue
                tj = t[j]
                F = scale * Pc
                if self.ramp > 0:
                    F = F * min(1.0, tj / self.ramp)
                if self.t0 - 1e-9 <= tj < self.t1 - 1e-9:
                    pw = -F * V[j] * self.L0 * self.dt
                    wp += np.maximum(pw, 0.0)
                    wn += np.minimum(pw, 0.0)
                if record_force:
                    i = int(np.searchsorted(sample_t, tj - 0.5 * self.dt))
                    if i < sample_t.size and abs(sample_t[i] - tj) < 0.5 * self.dt:
                        F_at[i] = F
        if not np.all(np.isfinite(wp)) or not np.all(np.isfinite(wn)):
            raise LampreyError("the replay produced non-finite work")
        E = wp.sum() + self.omega * abs(wn.sum())
        out = {"W_pos_i": wp, "W_neg_i": wn, "W_pos": float(wp.sum()), "W_neg": float(wn.sum()), "E": float(E)}
        if record_force:
            out["t_samples"], out["force"] = sample_t, F_at
        return out

    def stored_work(self, force=None):
        """W+ and W− of the stored segments over the window from the stored samples: −F·ΔL
        between samples with F the mean of the two ends (or from ``force`` at the same samples)."""
        sel = (self.tm >= self.t0 - 1e-9) & (self.tm <= self.t1 + 1e-9)
        F = self.Fs[sel] if force is None else force
        dL = np.diff(self.Ls[sel], axis=0) * self.L0
        pw = -0.5 * (F[1:] + F[:-1]) * dL
        return {"W_pos": float(np.maximum(pw, 0).sum()), "W_neg": float(np.minimum(pw, 0).sum())}

    def energy_totals(self):
        """The swimmer's exact cumulative W+ and W− of all its muscles over the window."""
        e = self.run["energy"]
        te = e["t"]
        ws = work_splits(e)
        i0, i1 = int(np.argmin(np.abs(te - self.t0))), int(np.argmin(np.abs(te - self.t1)))
        return {"W_pos": float(np.sum(ws["W_pos"][i1] - ws["W_pos"][i0])),
                "W_neg": float(np.sum(ws["W_neg"][i1] - ws["W_neg"][i0])), "duration": float(te[i1] - te[i0])}


def _rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def consistency(rp: Replay, base=None):
    """Replay with the run's own parameters against the run: force RMS (relative to the RMS
    stored force), and W+, W− relative differences, (a) at the samples (replayed vs stored
    force, the same −F·ΔL rule), (b) the replay's per-step work × n_muscles/n_stored against
    the swimmer's exact totals; also the fraction of stimulus samples rebuilt wrongly."""
    base = rp.integrate(record_force=True) if base is None or "force" not in base else base
    F = base["force"]
    ok = np.all(np.isfinite(F), axis=1)
    sel = (rp.tm >= rp.t0 - 1e-9) & (rp.tm <= rp.t1 + 1e-9)
    Fs = rp.Fs[sel][ok]
    rms = float(np.sqrt(np.mean((F[ok] - Fs) ** 2)) / np.sqrt(np.mean(Fs ** 2)))
    ws = rp.stored_work()
    wr = rp.stored_work(force=np.where(np.isfinite(F), F, rp.Fs[sel]))
    tot = rp.energy_totals()
    k = rp.n_muscles / rp.n
    return {"force_rms_rel": rms, "samples": int(ok.sum()),
            "W_pos_stored": ws["W_pos"], "W_neg_stored": ws["W_neg"],
            "W_pos_replay": wr["W_pos"], "W_neg_replay": wr["W_neg"],
            "W_pos_rel": _rel(wr["W_pos"], ws["W_pos"]), "W_neg_rel": _rel(wr["W_neg"], ws["W_neg"]),
            "W_pos_body_replay": k * base["W_pos"], "W_neg_body_replay": k * base["W_neg"],
            "W_pos_body_run": tot["W_pos"], "W_neg_body_run": tot["W_neg"],
            "W_pos_body_rel": _rel(k * base["W_pos"], tot["W_pos"]),
            "W_neg_body_rel": _rel(k * base["W_neg"], tot["W_neg"]),
            "stim_mismatch": rp.stimulus_mismatch(), "exact_start": rp.exact_start,
            "cyclic_warmup": rp.cyclic_warmup}


def study(code="VLWσ", root=None, variants=None, omega=0.2, run_dir_=None):
    """The force–velocity study of one stored run (module docstring). Returns a dict: code,
    window, U (cm/s), U_Ls, mass, n_stored, n_muscles, consistency, and ``variants``: per
    variant name, params (αm, αp, αmax), W_pos, W_neg, E (whole body, erg per unit depth),
    CoT (mJ cm⁻¹ g⁻¹, kinematics fixed), CoT_rel (relative to the run's own parameters)."""
    d = run_dir_ or run_dir(code, root)
    if not os.path.exists(os.path.join(d, "run.h5")):
        raise LampreyError(f"no finished run of {code} under {os.path.dirname(d)}")
    rp = Replay(d, omega=omega)
    a = analyze(d, omega=omega, t0=rp.t0, t1=rp.t1)
    U = a["U_Ls"] * rp.length
    dur = rp.t1 - rp.t0
    k = rp.n_muscles / rp.n
    out = {"code": rp.code.name, "folder": os.path.basename(d), "window_s": [rp.t0, rp.t1], "U": U,
           "U_Ls": a["U_Ls"], "mass": rp.mass, "n_stored": rp.n, "n_muscles": rp.n_muscles, "omega": omega,
           "CoT_run": a["CoT"], "variants": []}
    base = None
    for v in (VARIANTS if variants is None else variants):
        p, no_V = variant_params(rp.params, v)
        r = rp.integrate(p, no_V=no_V, record_force=base is None)
        if base is None:
            base = r
        E = k * r["E"]
        out["variants"].append({"name": v["name"], "alpha_m": p.alpha_m, "alpha_p": p.alpha_p,
                                "alpha_max": p.alpha_max, "no_V": bool(no_V),
                                "W_pos": k * r["W_pos"], "W_neg": k * r["W_neg"], "E": E,
                                "CoT": E / dur / (U * rp.mass) * en.ERG_TO_MJ})
    b = out["variants"][0]["CoT"]
    for v in out["variants"]:
        v["CoT_rel"] = v["CoT"] / b
    out["consistency"] = consistency(rp, base)
    return out


def omega_sensitivity(root=None, omegas=np.linspace(0, 1, 11), codes=None):
    """{code: {"omega": array, "CoT": array, "W_pos", "W_neg", "U", "CoT_analyze"}} for every
    stored code: CoT(ω) = (W+ + ω|W−|)/(duration·U·m_b) from the run's exact cumulative work
    over the analysis window (``CoT_analyze``: analyze()'s CoT at ω = 0.2, for comparison)."""
    omegas = np.asarray(omegas, float)
    if np.any(omegas < 0) or not np.all(np.isfinite(omegas)):
        raise LampreyError("omegas must be finite and >= 0")
    out = {}
    for c in (codes or ALL):
        d = run_dir(c, root)
        if not os.path.exists(os.path.join(d, "run.h5")):
            continue
        run = Run(d)
        a = analyze(d)
        t0, t1 = a["window_s"]
        e = run["energy"]
        te = e["t"]
        ws = work_splits(e)
        i0, i1 = int(np.argmin(np.abs(te - t0))), int(np.argmin(np.abs(te - t1)))
        wp = float(np.sum(ws["W_pos"][i1] - ws["W_pos"][i0]))
        wn = float(np.sum(ws["W_neg"][i1] - ws["W_neg"][i0]))
        dur = float(te[i1] - te[i0])
        U = a["U_Ls"] * run.metadata["length"]
        P = (wp + omegas * abs(wn)) / dur
        out[parse_code(c).name] = {"omega": omegas, "CoT": P / (U * run.metadata["mass"]) * en.ERG_TO_MJ,
                                   "W_pos": wp, "W_neg": wn, "U": U, "CoT_analyze": a["CoT"],
                                   "configured_code": a["code"]}
    return out

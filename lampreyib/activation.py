r"""The imposed activation wave and the muscle forces on the body (paper §2.2; the book's chapter "Body, fluid and coupling").

Stimulus
    A step wave of period T = 1 s and duty 0.36 on each side, the right side half a period
    after the left, travelling from head to tail at speed Vact. A muscle whose midpoint is at
    arclength s on side σ (0 = left, 1 = right) is stimulated (u = 1) when

        frac((t − t0 − (s − s0)/Vact)/T − σ·lag) < duty                                (A1)

    and u = 0 otherwise; the muscles of the passive head (s < 0.12 L) are never stimulated, and
    nothing is stimulated before the wave's first onset there, t0 + (s − s0)/Vact + σ·lag·T (the
    body starts at rest and the first wave leaves the head at t0).
    Default Vact = 0.93 L/s: the paper says that "one-third of each lateral side is active at
    any given time", and a band of active muscle of length duty·T·Vact equals L/3 for
    Vact = (L/3)/(0.36 s) = 0.926 L/s (paper §2.2). (The reported neuromechanical phase lag,
    0.14 with a body wave of 0.75 L/s, would instead imply ≈ 0.87 L/s: pass vact=0.87 for that.)
    With the passive head, the active length of a side at a given instant is 0.28–0.33 L (a
    band of 0.335 L, clipped by the ends of the active region [0.12 L, L]).

Muscle force (paper §2.2)
    F_i = Fmax · taper_i · Pc_i   [dyn/cm, per unit depth]

    along lateral link i, pulling its two end nodes together (``Structure.forces(...,
    link_tension=T)``); taper_i = w_i/w_max; Pc_i from :class:`lampreyib.muscle.MuscleBank`,
    which takes the segment length and rate in units of the rest length L0 (the link length of
    the straight body): L/L0 and (dL/dt)/L0 [1/s].
    Default Fmax = f·P0·w_max/6 with f = FMAX_FACTOR of the body: 0.35 for the thin body
    (1.03e4 dyn/cm), 1.5 for the wide one (P0·w_max/4 ≈ 1.5e5 dyn/cm). P0·w_max/6 is the isometric
    stress P0 = 60.86 mN/mm² acting on the lateral fibre of a three-fibre beam with the body's
    second moment (each lateral fibre has a cross-section w/6 at ±w/2: 2·(w/6)·(w/2)² = w³/12).
    The factor is the calibration (book, "Body, fluid and coupling"); for the wide body: the paper's tail-beat
    "amplitude of about 0.12 L" is read as half the peak-to-peak excursion (the reading under
    which its St = fA/U ≈ 0.5 at U ≈ 0.5 L/s holds), i.e. about 0.24 L peak to peak. At
    P0·w_max/6 the paper-profile `VLWσ` swept its tail over 0.128 L and barely moved; at
    P0·w_max/3 it reached 0.22–0.26 L at first but `000S`, without the length dependence that
    limits force at short lengths, compressed a lateral link to half its rest length within
    2.2 s. P0·w_max/4 gives 0.15–0.24 L for both.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import LampreyError, check_number
from .muscle import P0_TABLE1, MuscleBank

LEFT, RIGHT = 0, 1
#: P0 of Table 1 in dyn/cm² (60.86 mN/mm² = 6.086e5 dyn/cm²)
P0_CGS = P0_TABLE1 * 1e4


def _finite(name, v, positive=True, allow_zero=False):
    return check_number("activation parameter", name, v, positive=positive, allow_zero=allow_zero)


def _side(side):
    if isinstance(side, str):
        k = side.strip().lower()
        if k in ("left", "l"):
            return LEFT
        if k in ("right", "r"):
            return RIGHT
        raise LampreyError(f"side = {side!r}; expected 'left', 'right', 0 or 1")
    a = np.asarray(side)
    if a.dtype.kind not in "iub" or np.any((a != LEFT) & (a != RIGHT)):
        raise LampreyError(f"side must be 'left', 'right', 0 (left) or 1 (right), got {side!r}")
    return a.astype(np.intp)


@dataclass(frozen=True)
class ActivationWave:
    """The imposed step wave (Eq. A1 of the module docstring).

    length      body length L [cm] (Vact is given in L/s)
    period      T [s]; 1
    duty        fraction of the period a muscle is stimulated; 0.36
    vact        wave speed Vact [L/s], head to tail; 0.93 (see the module docstring)
    lag         right side after the left, in periods; 0.5
    t0, s0      the left muscle at arclength s0 [cm] switches on at t0 [s]; 0, 0 (the head)
    passive     passive head fraction of L: no stimulus at s < passive·L; 0.12
    """

    length: float = 4.0 * math.pi
    period: float = 1.0
    duty: float = 0.36
    vact: float = 0.93
    lag: float = 0.5
    t0: float = 0.0
    s0: float = 0.0
    passive: float = 0.12

    def __post_init__(self):
        _finite("length", self.length)
        _finite("period", self.period)
        _finite("vact", self.vact)
        _finite("duty", self.duty, allow_zero=True)
        if self.duty > 1:
            raise LampreyError(f"activation parameter duty = {self.duty!r}; expected a fraction in [0, 1]")
        _finite("lag", self.lag, positive=False)
        _finite("t0", self.t0, positive=False)
        _finite("s0", self.s0, positive=False)
        _finite("passive", self.passive, allow_zero=True)
        if self.passive >= 1:
            raise LampreyError(f"activation parameter passive = {self.passive!r}; expected a fraction in [0, 1)")

    @property
    def speed(self):
        """Vact in cm/s."""
        return self.vact * self.length

    def onset(self, s, side, cycle=0):
        """Onset time [s] of the stimulus of cycle ``cycle`` for muscles at s [cm] on ``side``."""
        sd = _side(side)
        return self.t0 + (np.asarray(s, dtype=np.float64) - self.s0) / self.speed \
            + (sd * self.lag + cycle) * self.period

    def phase(self, t, s, side):
        """Phase in [0, 1) of the stimulus cycle at time t for muscles at s on ``side``."""
        sd = _side(side)
        x = (t - self.t0 - (np.asarray(s, dtype=np.float64) - self.s0) / self.speed) / self.period - sd * self.lag
        return x - np.floor(x)

    def stimulus(self, t, s_muscle, side):
        """0/1 float64 array: the stimulus u of muscles at arclengths s_muscle [cm] on ``side`` at t [s]."""
        if not (isinstance(t, (int, float, np.floating, np.integer)) and math.isfinite(t)):
            raise LampreyError(f"stimulus: t = {t!r}; expected a finite time")
        s = np.asarray(s_muscle, dtype=np.float64)
        if not np.all(np.isfinite(s)):
            raise LampreyError("stimulus: s_muscle contains non-finite arclengths")
        u = (self.phase(t, s, side) < self.duty).astype(np.float64)
        u[s < self.passive * self.length] = 0.0
        u[t < self.onset(s, side, 0)] = 0.0  # the wave starts at t0: no stimulus before its first onset
        return u


#: the default wave for the reference body
DEFAULT_WAVE = ActivationWave()


def stimulus(t, s_muscle, side, wave: ActivationWave | None = None):
    """u(t) ∈ {0, 1} for muscles at arclengths s_muscle [cm] on ``side`` ('left'/'right' or 0/1)."""
    return (DEFAULT_WAVE if wave is None else wave).stimulus(t, s_muscle, side)


#: Fmax in units of P0·w_max/6 (the isometric force of a lateral fibre of the widest section,
#: module docstring) for each named body (``BodyConfig.width_profile``), calibrated so that
#: `VLWσ` sweeps its tail over about 0.24 L peak to peak: the wide body on h = L/68 (1.5), the
#: thin body on h = L/137 (0.35: 1.03e4 dyn/cm; in 3-s runs `VLWσ` swept its tail over 0.262 L
#: over 1-3 s at 0.35 and 0.282 L at 0.4, still settling; the Body chapter, "Muscles and activation")
FMAX_FACTOR = {"thin": 0.35, "wide": 1.5}


def default_fmax(body):
    """FMAX_FACTOR·P0·w_max/6 [dyn/cm] (module docstring) for the body's width profile: a
    multiple of the isometric force of a lateral fibre of the widest section, calibrated to the
    paper's tail-beat amplitude."""
    return FMAX_FACTOR[body.config.width_profile] * P0_CGS * body.w_max / 6.0


def fmax_of(config, metadata=None):
    """The Fmax [dyn/cm] a stored run used: its configuration's, else the one in its metadata,
    else the default of this code for its body (runs before the metadata kept it, all of them
    on the wide body: a configuration of then names no width profile)."""
    v = (config.get("activation") or {}).get("Fmax")
    if v is None and metadata:
        v = metadata.get("Fmax")
    if v is None:
        from .body import BodyConfig, build_body

        v = default_fmax(build_body(BodyConfig(**{"width_profile": "wide", **(config.get("body") or {})})))
    return float(v)


class MuscleDrive:
    """The muscles of a body: stimulus, inputs of the MuscleBank, and the link tensions.

    Muscle k (0 ≤ k < 2n) is lateral link ``links[k]``: the left side first (k = i), then the
    right (k = n + i). Only the active muscles (outside the passive head) are integrated: the
    MuscleBank has ``n_active`` segments, indexed by ``active_index`` into the 2n muscles.

    Per step (forward Euler, like the muscle kernel)::

        Lrel, Vrel = drive.inputs(X, V)          # L/L0 and (dL/dt)/L0 of the active muscles
        u = drive.stimulus(t)
        Pc = drive.bank.step(Lrel, Vrel, u, dt)  # Pc at the state before the step
        T = drive.link_tension(Pc)               # (M,) for Structure.forces(X, link_tension=T)

    or simply ``T = drive.step(X, V, t, dt)``.
    """

    def __init__(self, body, code="VLWσ", wave: ActivationWave | None = None, Fmax=None, params=None):
        self.body = body
        st = body.structure
        n = body.n_segments
        self.wave = ActivationWave(length=body.length, passive=body.config.head_passive) if wave is None else wave
        if abs(self.wave.length - body.length) > 1e-9 * body.length:
            raise LampreyError(f"activation wave length {self.wave.length} cm differs from the body length {body.length} cm")
        self.Fmax = default_fmax(body) if Fmax is None else _finite("Fmax", Fmax, allow_zero=True)
        self.links = np.concatenate([np.arange(st.n_links)[body.muscle_left], np.arange(st.n_links)[body.muscle_right]])
        self.side = np.repeat([LEFT, RIGHT], n)
        self.s = np.tile(body.s_muscle, 2)
        self.L0 = np.tile(body.L0, 2)
        self.taper = np.tile(body.taper, 2)
        act = np.tile(body.active, 2) & (self.s >= self.wave.passive * body.length)
        self.active_index = np.flatnonzero(act)
        self.n_active = self.active_index.size
        self._links_a = np.ascontiguousarray(self.links[self.active_index])
        self._L0_a = np.ascontiguousarray(self.L0[self.active_index])
        self._ia = np.ascontiguousarray(st.link_a[self._links_a])   # end nodes of the active muscle links
        self._ib = np.ascontiguousarray(st.link_b[self._links_a])
        self._Lbuf = np.empty(self._links_a.size)
        self._Rbuf = np.empty(self._links_a.size)
        self._s_a = self.s[self.active_index]
        self._side_a = self.side[self.active_index]
        self._scale = self.Fmax * self.taper[self.active_index]
        self.bank = MuscleBank(max(self.n_active, 1), code, params)
        self._T = np.zeros(st.n_links)
        self._u = np.zeros(self.n_active)
        # the terms of ActivationWave.phase and .onset that do not depend on t, per active muscle
        # (the same expressions, so the stimulus is the same to the bit, at a fraction of the cost)
        w = self.wave
        self._delay = (self._s_a - w.s0) / w.speed
        self._lag = self._side_a * w.lag
        self._onset0 = w.t0 + self._delay + (self._side_a * w.lag + 0) * w.period
        self._passive_a = self._s_a < w.passive * w.length

    def stimulus(self, t):
        """(n_active,) 0/1 stimulus of the active muscles at time t (ActivationWave.stimulus of
        each muscle's arclength and side)."""
        if not (isinstance(t, (int, float, np.floating, np.integer)) and math.isfinite(t)):
            raise LampreyError(f"stimulus: t = {t!r}; expected a finite time")
        w = self.wave
        x = (t - w.t0 - self._delay) / w.period - self._lag
        on = (x - np.floor(x)) < w.duty
        on &= ~self._passive_a
        on &= ~(t < self._onset0)
        self._u[...] = on
        return self._u

    def stimulus_all(self, t):
        """(2n,) stimulus of every muscle (0 on the passive head), left side first."""
        n = self.body.n_segments
        return np.concatenate([self.wave.stimulus(t, self.s[:n], LEFT), self.wave.stimulus(t, self.s[n:], RIGHT)])

    def inputs(self, X, V):
        """(L/L0, (dL/dt)/L0) of the active muscles, C-contiguous float64 (MuscleBank inputs)."""
        from .structure import _links

        if _links is None:
            st = self.body.structure
            L = st.link_lengths(X)[self._links_a]
            R = st.link_rates(X, V)[self._links_a]
        else:   # the same kernels on the active muscle links only (the same numbers, 1/8 of the work)
            X = np.ascontiguousarray(X, dtype=np.float64)
            V = np.ascontiguousarray(V, dtype=np.float64)
            L, R = self._Lbuf, self._Rbuf
            _links.link_lengths(X, self._ia, self._ib, L)
            _links.link_rates(X, V, self._ia, self._ib, R)
        return np.ascontiguousarray(L / self._L0_a), np.ascontiguousarray(R / self._L0_a)

    def link_tension(self, Pc, out=None):
        """(M,) link tension [dyn/cm]: Fmax·taper·Pc on the active muscle links, 0 elsewhere."""
        T = self._T if out is None else out
        T[...] = 0.0
        T[self._links_a] = self._scale * np.asarray(Pc)[: self.n_active]
        return T

    def step(self, X, V, t, dt):
        """Advance the muscles by dt from time t; returns the link tension of the state before the step."""
        Lr, Vr = self.inputs(X, V)
        Pc = self.bank.step(Lr, Vr, self.stimulus(t), dt)
        return self.link_tension(Pc)

    def muscle_force(self, Pc):
        """(n_active,) F_i = Fmax·taper_i·Pc_i [dyn/cm]."""
        return self._scale * np.asarray(Pc)[: self.n_active]


def active_fraction(wave: ActivationWave, s_muscle, t, side=LEFT):
    """Fraction of the muscles at s_muscle (one side, passive head included) stimulated at each time t."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    return np.array([wave.stimulus(float(tt), s_muscle, side).mean() for tt in t])

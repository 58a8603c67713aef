"""The single-segment muscle model (Hamlet, Fauci & Tytell 2015, §2.1, Eqs. 1-13).

A muscle segment is a contractile element (force ``Pc = λ(lc)·α(vc)·Caf``, Eq. 1) in series
with a damped elastic element of stiffness ``μ`` and mass ``ms`` (Eq. 2). Calcium is released
while the stimulus is on and binds to the fibres (Eqs. 9-10); work done while shortening
speeds up deactivation through ``m`` (Eqs. 11-13). Lengths are in units of the rest length
L0, forces in units of P0, time in seconds.

Public API
----------
TABLE1          the published parameters (:class:`MuscleParams`)
drive           integrate one segment under prescribed L(t), dL/dt, stimulus
work_loop       the Fig. 4 protocol for one phase (``work_loops`` for several at once)
fit             least-squares fit of k1, k2, k30, k40, km1, km2, ms, ds to measured traces
step, step_numpy  one forward-Euler step of N segments: compiled kernel and NumPy reference

The compiled kernel is ``lampreyib._muscle`` (source ``ext/muscle.pyx``).
"""
from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from . import _muscle
from .codes import SPRING_SIGMA, SPRING_STIFF, parse_code
from .errors import LampreyError

PARAM_NAMES = ("alpha_m", "alpha_p", "alpha_min", "alpha_max", "lambda2", "lambda_min",
               "lambda_max", "mu0", "mu1", "ds", "ms", "k1", "k2", "k30", "k40", "km1", "km2",
               "lc0", "C", "S")
TRACE_VARS = ("Pc", "lc", "vc", "lam", "alpha", "ls", "vs", "Ca", "Caf", "m", "mu")
FIT_NAMES = ("k1", "k2", "k30", "k40", "km1", "km2", "ms", "ds")
#: lower bounds of the fit (everything else: 0)
LOWER = {"ms": 1e-3, "ds": 1e-3}
STATE_VARS = ("ls", "vs", "Ca", "Caf", "m")

#: Fig. 4 protocol (paper §2.1, Fig. 4): L(t) = LBAR + AMP·cos(2π(t − φ)) at 1 Hz, stimulus for 0.36 s
LBAR, AMP, FREQ, DUTY = 0.918, 0.0425, 1.0, 0.36
PHASES = tuple(round(0.1 * i, 1) for i in range(10))
#: rest length of the measured segment (mm), from the data's README (lampreyib/data/README.md)
L0_MM = 2.94
#: the two candidate values: Table 1's and those of the authors' own single-segment script
#: (tytell/muscle, ChristysModel.m for lc0; its fitting scripts for P0); see the book's "The muscle model"
LC0_TABLE1, LC0_SCRIPT = 0.91, 0.9678
P0_TABLE1, P0_SCRIPT = 60.86, 67.0


@dataclass(frozen=True)
class MuscleParams:
    """Parameters of the segment model; the defaults are the paper's Table 1.

    Units: lengths in L0, forces in P0, time in s. ``alpha_m``, ``alpha_p``, ``ds`` in s;
    rate constants ``k1 … km2`` in 1/s; ``ms`` in s²; ``P0`` in mN/mm² (used only to put
    forces in physical units).
    """

    alpha_m: float = 0.80       #: slope of α(vc) when shortening (vc ≤ 0), Eqs. 5, 7
    alpha_p: float = 2.90       #: slope of α(vc) when lengthening (vc > 0), Eqs. 5, 7
    alpha_min: float = 0.0      #: lower clip of α
    alpha_max: float = 1.8      #: upper clip of α
    lambda2: float = -20.0      #: curvature of the force-length parabola λ(lc), Eq. 4 (negative)
    lambda_min: float = 0.0     #: lower clip of λ
    lambda_max: float = 1.0     #: upper clip of λ
    mu0: float = 1.0            #: series stiffness without calcium, Eq. 3
    mu1: float = 23.0           #: calcium-dependent part of the series stiffness, Eq. 3
    ds: float = 0.2802          #: damping of the series element, Eq. 2
    ms: float = 0.0542          #: mass of the series element, Eq. 2
    k1: float = 6.7281          #: calcium release rate (stimulus on), Eq. 9
    k2: float = 23.2794         #: calcium uptake rate (stimulus off), Eq. 9
    k30: float = 51.3537        #: binding rate at m = 1, Eq. 11
    k40: float = 19.3801        #: unbinding rate at m = 1, Eq. 11
    km1: float = 17.5804        #: growth of m with shortening work, Eqs. 12-13
    km2: float = 6.0156         #: decay of m back to 1, Eqs. 12-13
    lc0: float = LC0_TABLE1     #: optimal contractile length of λ(lc), Eq. 4
    C: float = 2.0              #: total calcium, Eq. 9
    S: float = 6.0              #: uptake saturation constant, Eq. 9
    P0: float = P0_TABLE1       #: isometric stress, mN/mm²

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise LampreyError(f"muscle parameter {f.name} must be a number, got {v!r}")
            v = float(v)
            if not math.isfinite(v):
                raise LampreyError(f"muscle parameter {f.name} is {v}; it must be finite")
            if f.name != "lambda2" and v < 0:
                raise LampreyError(f"muscle parameter {f.name} is negative ({v:g}); it must be >= 0")
            object.__setattr__(self, f.name, v)
        for name in ("ms", "P0", "lc0", "C"):
            if getattr(self, name) <= 0:
                raise LampreyError(f"muscle parameter {name} must be > 0, got {getattr(self, name):g}")
        if self.alpha_min > self.alpha_max:
            raise LampreyError(f"alpha_min ({self.alpha_min:g}) exceeds alpha_max ({self.alpha_max:g})")
        if self.lambda_min > self.lambda_max:
            raise LampreyError(f"lambda_min ({self.lambda_min:g}) exceeds lambda_max ({self.lambda_max:g})")

    def replace(self, **changes) -> "MuscleParams":
        """A copy with some values changed (validated); unknown names raise LampreyError."""
        bad = [k for k in changes if k not in self.names()]
        if bad:
            raise LampreyError(f"unknown muscle parameter(s) {', '.join(bad)}; known: {', '.join(self.names())}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def names(cls):
        return tuple(f.name for f in dataclasses.fields(cls))

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def as_array(self) -> np.ndarray:
        """The kernel's parameter vector, in the order of PARAM_NAMES."""
        return np.array([getattr(self, n) for n in PARAM_NAMES], dtype=np.float64)


#: The paper's Table 1 (with lc0 = 0.91 and P0 = 60.86 mN/mm² as printed there).
TABLE1 = MuscleParams()


def _params(params) -> MuscleParams:
    if params is None:
        return TABLE1
    if isinstance(params, MuscleParams):
        return params
    if isinstance(params, dict):
        return TABLE1.replace(**params)
    raise LampreyError(f"params must be a MuscleParams or a dict, got {type(params).__name__}")


# --------------------------------------------------------------------------- kinetics (Eqs. 1-13)
def initial_state(n: int = 1) -> np.ndarray:
    """State of n segments at rest: ls = vs = Ca = Caf = 0, m = 1. Shape (5, n)."""
    s = np.zeros((5, n))
    s[4] = 1.0
    return s


def lam_of(lc, params=None):
    """Force-length factor λ(lc), Eqs. 4 and 6 (an inverted parabola clipped to [λmin, λmax])."""
    p = _params(params)
    return np.clip(1.0 + p.lambda2 * (np.asarray(lc, float) - p.lc0) ** 2, p.lambda_min, p.lambda_max)


def alpha_of(vc, params=None):
    """Force-velocity factor α(vc), Eqs. 5 and 7 (slope αm shortening, αp lengthening, clipped)."""
    p = _params(params)
    vc = np.asarray(vc, float)
    return np.clip(np.where(vc <= 0, 1.0 + p.alpha_m * vc, 1.0 + p.alpha_p * vc), p.alpha_min, p.alpha_max)


def mu_of(Caf, spring, params=None):
    """Series stiffness μ, Eq. 3: μ0 + μ1·Caf (σ), μ0 + μ1 (S, stiff) or μ0 (0, soft)."""
    p = _params(params)
    Caf = np.asarray(Caf, float)
    if spring == SPRING_SIGMA:
        return p.mu0 + p.mu1 * Caf
    if spring == SPRING_STIFF:
        return np.full_like(Caf, p.mu0 + p.mu1)
    return np.full_like(Caf, p.mu0)


def step_numpy(state, L, V, u, dt, params=None, code="VLWσ"):
    """NumPy reference of one forward-Euler step of N segments (the twin of ``_muscle.step``).

    state: (5, N) array (ls, vs, Ca, Caf, m), advanced in place. Returns Pc before the step.
    """
    p = _params(params)
    c = parse_code(code)
    ls, vs, Ca, Caf, m = state
    lc = L - ls                                                   # Eq. 8
    vc = V - vs
    lam = lam_of(lc, p) if c.L else np.ones_like(lc)              # Eqs. 4, 6
    alp = alpha_of(vc, p) if c.V else np.ones_like(vc)            # Eqs. 5, 7
    Pc = lam * alp * Caf                                          # Eq. 1
    mu = mu_of(Caf, c.spring, p)                                  # Eq. 3
    if c.W:                                                       # Eqs. 11-13
        sm = np.sqrt(m)
        k3, k4 = p.k30 / sm, p.k40 * sm
        dm = np.where(vc < 0, -p.km1 * Pc * vc, -p.km2 * (m - 1.0))
    else:
        k3, k4, dm = p.k30, p.k40, np.zeros_like(m)
    flux = (k4 * Caf - k3 * Ca) * (1.0 - Caf)                     # Eqs. 9-10
    dCa = flux + u * p.k1 * (p.C - Ca - Caf) + (1.0 - u) * p.k2 * Ca * (p.C - p.S - Ca - Caf)
    dCaf = -flux
    dvs = (Pc - p.ds * vs - mu * ls) / p.ms                       # Eq. 2
    state[0] = ls + dt * vs
    state[1] = vs + dt * dvs
    state[2] = Ca + dt * dCa
    state[3] = Caf + dt * dCaf
    state[4] = m + dt * dm
    return Pc


def rhs(state, L, V, u, params=None, code="VLWσ"):
    """Time derivative of the state (5, N) for the given inputs (used by the solve_ivp checks)."""
    s = np.array(state, dtype=float, copy=True)
    s0 = s.copy()
    step_numpy(s, L, V, u, 1.0, params, code)
    return s - s0


def _c64(a, name, shape=None):
    a = np.ascontiguousarray(a, dtype=np.float64)
    if shape is not None and a.shape != shape:
        raise LampreyError(f"{name} has shape {a.shape}; expected {shape}")
    return a


def step(state, L, V, u, dt, params=None, code="VLWσ", Pc_out=None):
    """One forward-Euler step of N segments with the compiled kernel (in place).

    state: (5, N) C-contiguous float64 (ls, vs, Ca, Caf, m); L, V, u: (N,). Returns Pc (N,)
    at the state before the step. This is the call the swimmer makes for its muscles.
    """
    c = parse_code(code)
    p = _params(params)
    if not (isinstance(state, np.ndarray) and state.dtype == np.float64 and state.flags.c_contiguous
            and state.ndim == 2 and state.shape[0] == 5):
        raise LampreyError("state must be a C-contiguous float64 array of shape (5, N)")
    n = state.shape[1]
    L = _c64(L, "L", (n,))
    V = _c64(V, "V", (n,))
    u = _c64(u, "u", (n,))
    if Pc_out is None:
        Pc_out = np.empty(n)
    _muscle.step(state, L, V, u, float(dt), p.as_array(), c.flags, c.spring, Pc_out)
    return Pc_out


class MuscleBank:
    """N segments with one parameter set and one code: the swimmer's muscles.

    Holds the state (5, N) and the kernel's arguments so that :meth:`step` costs one call
    into compiled code and no validation per step (inputs are checked once, in ``check``).
    """

    def __init__(self, n, code="VLWσ", params=None, state=None):
        if int(n) != n or n < 1:
            raise LampreyError(f"number of segments must be a positive integer, got {n!r}")
        self.code = parse_code(code)
        self.params = _params(params)
        self._p = self.params.as_array()
        self._flags, self._spring = self.code.flags, self.code.spring
        self.state = initial_state(int(n)) if state is None else _c64(state, "state", (5, int(n))).copy()
        self.Pc = np.zeros(int(n))

    @property
    def n(self):
        return self.state.shape[1]

    def check(self, L, V, u):
        """Validate the input arrays once (shape (N,), C-contiguous float64, finite)."""
        for name, a in (("L", L), ("V", V), ("u", u)):
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous
                    and a.shape == (self.n,)):
                raise LampreyError(f"{name} must be a C-contiguous float64 array of shape ({self.n},)")
            if not np.all(np.isfinite(a)):
                raise LampreyError(f"{name} contains non-finite values")

    def step(self, L, V, u, dt):
        """Advance every segment by dt (forward Euler); returns Pc at the state before the step."""
        _muscle.step(self.state, L, V, u, dt, self._p, self._flags, self._spring, self.Pc)
        return self.Pc

    def diagnostics(self, L, V):
        """lc, vc, λ, α, Pc, μ of the current state (dict of (N,) arrays), without stepping."""
        rec = np.empty((1, len(TRACE_VARS), self.n))
        s = self.state.copy()
        _muscle.integrate(s, L[None, :].copy(), V[None, :].copy(), np.zeros((1, self.n)), 0.0,
                          self._p, self._flags, self._spring, rec, 1)
        return {k: rec[0, i].copy() for i, k in enumerate(TRACE_VARS)}


# --------------------------------------------------------------------------- traces
@dataclass
class Trace:
    """The time course of one segment: one value per entry of ``t``.

    Attributes ``Pc, lc, vc, lam, alpha, ls, vs, Ca, Caf, m, mu`` (model units) and the inputs
    ``t, L, V, stim``; ``force`` is Pc·P0 in mN/mm².
    """

    t: np.ndarray
    L: np.ndarray
    V: np.ndarray
    stim: np.ndarray
    code: str
    params: MuscleParams
    Pc: np.ndarray = field(repr=False, default=None)
    lc: np.ndarray = field(repr=False, default=None)
    vc: np.ndarray = field(repr=False, default=None)
    lam: np.ndarray = field(repr=False, default=None)
    alpha: np.ndarray = field(repr=False, default=None)
    ls: np.ndarray = field(repr=False, default=None)
    vs: np.ndarray = field(repr=False, default=None)
    Ca: np.ndarray = field(repr=False, default=None)
    Caf: np.ndarray = field(repr=False, default=None)
    m: np.ndarray = field(repr=False, default=None)
    mu: np.ndarray = field(repr=False, default=None)
    phase: float | None = None

    @property
    def force(self):
        """Contractile force in mN/mm² (Pc·P0)."""
        return self.Pc * self.params.P0

    def work(self, L0_mm: float = L0_MM):
        """(net, positive, negative) work over the trace, ∫F·(−dL/dt)dt with F in mN/mm², L in mm."""
        return loop_work(self.force, self.V * L0_mm, self.t)


def _check_1d(name, a, n=None):
    try:
        a = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise LampreyError(f"{name} must be an array of numbers") from None
    if a.ndim != 1:
        raise LampreyError(f"{name} must be one-dimensional, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise LampreyError(f"{name} has {a.shape[0]} entries but t has {n}; arrays must have the same length")
    if not np.all(np.isfinite(a)):
        raise LampreyError(f"{name} contains NaN or infinite values (first at index {int(np.argmax(~np.isfinite(a)))})")
    return a


def _uniform_dt(t):
    if t.shape[0] < 2:
        raise LampreyError("t must have at least two entries")
    d = np.diff(t)
    dt = (t[-1] - t[0]) / (t.shape[0] - 1)
    if dt <= 0 or np.max(np.abs(d - dt)) > 1e-9 * max(1.0, abs(t[-1])) + 1e-6 * dt:
        raise LampreyError("t must be uniformly spaced and increasing (forward Euler steps of one size)")
    return float(dt)


def _run(state, L, V, u, dt, p, c, stride=1):
    """Run the compiled time loop over (nt, N) inputs; returns rec (nrec, 11, N)."""
    nt = L.shape[0]
    nrec = (nt - 1) // stride + 1
    rec = np.empty((nrec, len(TRACE_VARS), L.shape[1]))
    _muscle.integrate(state, L, V, u, float(dt), p.as_array(), c.flags, c.spring, rec, int(stride))
    return rec


def drive(t, L, V, stim, code="VLWσ", params=None, state0=None):
    """Integrate one segment under a prescribed length L(t), rate V(t) = dL/dt and stimulus.

    t: uniformly spaced times (s); L: length / L0; V: dL/dt in L0/s; stim: stimulus in [0, 1]
    (the value at t_k holds over [t_k, t_{k+1})). Forward Euler with the spacing of t, from the
    rest state (or ``state0``, 5 values ls, vs, Ca, Caf, m). Returns a :class:`Trace` whose
    arrays hold one value per entry of t (the state at that time).
    """
    c = parse_code(code)
    p = _params(params)
    t = _check_1d("t", t)
    n = t.shape[0]
    L = _check_1d("L", L, n)
    V = _check_1d("V", V, n)
    stim = _check_1d("stim", stim, n)
    if np.any((stim < 0) | (stim > 1)):
        raise LampreyError("stim must lie in [0, 1]")
    dt = _uniform_dt(t)
    state = initial_state(1)
    if state0 is not None:
        s0 = _check_1d("state0", state0, 5)
        state[:, 0] = s0
    rec = _run(state, L[:, None].copy(), V[:, None].copy(), stim[:, None].copy(), dt, p, c)
    return _trace(rec[:, :, 0], t, L, V, stim, c, p)


def _trace(rec, t, L, V, stim, c, p, phase=None):
    cols = {name: np.ascontiguousarray(rec[:, i]) for i, name in enumerate(TRACE_VARS)}
    return Trace(t=t, L=L, V=V, stim=stim, code=c.name, params=p, phase=phase, **cols)


def stimulus(t, dt=None, period=1.0 / FREQ, duty=DUTY, onset=0.0):
    """Step stimulus: 1 while ((t − onset) mod period) < duty, else 0.

    When the time grid is k·dt and dt divides period and duty (as in Fig. 4) the switch is
    decided in integer steps, so that it falls exactly on a step boundary.
    """
    t = np.asarray(t, float)
    if dt:
        nper, non = period / dt, duty / dt
        if abs(nper - round(nper)) < 1e-6 and abs(non - round(non)) < 1e-6:
            k = np.rint((t - onset) / dt).astype(np.int64)
            return (np.mod(k, int(round(nper))) < int(round(non))).astype(float)
    return (np.mod(t - onset, period) < duty).astype(float)


def protocol_inputs(phases, dt=2.5e-5, cycles=1, Lbar=LBAR, amp=AMP):
    """Inputs of the Fig. 4 protocol for several phases: t (nt,), L, V, u (nt, nphase)."""
    phases = np.atleast_1d(np.asarray(phases, float))
    if not np.all(np.isfinite(phases)):
        raise LampreyError("phases must be finite numbers")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise LampreyError(f"dt must be a positive number, got {dt!r}")
    if not (cycles > 0):
        raise LampreyError(f"cycles must be positive, got {cycles!r}")
    nt = int(round(cycles / FREQ / dt)) + 1
    t = np.arange(nt) * dt
    arg = 2 * np.pi * FREQ * (t[:, None] - phases[None, :])
    L = np.ascontiguousarray(Lbar + amp * np.cos(arg))
    V = np.ascontiguousarray(-2 * np.pi * FREQ * amp * np.sin(arg))
    u = np.ascontiguousarray(np.repeat(stimulus(t, dt)[:, None], phases.size, axis=1))
    return t, L, V, u


def work_loops(phases=PHASES, code="VLWσ", params=None, dt=2.5e-5, cycles=1, record_every=1):
    """The Fig. 4 protocol for several phases at once (one compiled loop); list of Traces.

    ``record_every`` > 1 keeps every k-th step only (the fit uses the data's 5 ms sampling).
    """
    c = parse_code(code)
    p = _params(params)
    phases = np.atleast_1d(np.asarray(phases, float))
    t, L, V, u = protocol_inputs(phases, dt, cycles)
    state = initial_state(phases.size)
    rec = _run(state, L, V, u, dt, p, c, stride=record_every)
    sl = slice(None, None, record_every)
    return [_trace(rec[:, :, i], t[sl], L[sl, i], V[sl, i], u[sl, i], c, p, phase=float(ph))
            for i, ph in enumerate(phases)]


def work_loop(phase, code="VLWσ", params=None, dt=2.5e-5, cycles=1):
    """The Fig. 4 protocol for one phase φ: L(t) = 0.918 + 0.0425·cos(2π(t − φ)) at 1 Hz,
    stimulus for the first 0.36 s of each cycle, from rest, forward Euler at ``dt``."""
    return work_loops([phase], code, params, dt, cycles)[0]


# --------------------------------------------------------------------------- work and energetics
def loop_work(F, dLdt, t):
    """(net, positive, negative) work ∫ F·(−dL/dt) dt (trapezoid rule).

    Shortening under tension (dL/dt < 0, F > 0) is positive work, as in the paper's Eq. 18.
    """
    F, dLdt, t = (np.asarray(a, float) for a in (F, dLdt, t))
    pw = -F * dLdt
    trap = lambda y: float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))  # noqa: E731
    return trap(pw), trap(np.maximum(pw, 0)), trap(np.minimum(pw, 0))


def metabolic_cost(w_pos, w_neg, omega=0.2):
    """Metabolic work W+ + ω|W−| (paper Eq. 19); ω is the cost of negative work relative to positive."""
    if not (0 <= omega):
        raise LampreyError(f"omega must be >= 0, got {omega}")
    return np.asarray(w_pos) + omega * np.abs(np.asarray(w_neg))


# --------------------------------------------------------------------------- measured data
#: environment variable naming another measured work-loop CSV to read instead of the packaged one
DATA_ENV = "LAMPREYIB_WILLIAMS_DATA"
#: the measured work loops shipped with the package (lampreyib/data/, source and citation in its README)
DATA_FILE = "williams_sines_1hz.csv"


def packaged_data_path() -> Path:
    """The measured work loops shipped with lampreyib: T. L. Williams' recordings from the public
    repository tytell/muscle (``lampreyib/data/williams_sines_1hz.csv``; see ``lampreyib/data/README.md``)."""
    return Path(str(resources.files(__package__).joinpath("data").joinpath(DATA_FILE)))


def default_data_path() -> Path:
    """The measured work loops read by default: the file named by $LAMPREYIB_WILLIAMS_DATA if set
    (FileNotFoundError, one line, if it does not exist), else :func:`packaged_data_path`."""
    env = os.environ.get(DATA_ENV)
    if env:
        path = Path(env).expanduser()
        if not path.is_file():
            raise FileNotFoundError(f"{DATA_ENV}={env}: no such file (unset it to use the measured "
                                    "data shipped with lampreyib)")
        return path
    return packaged_data_path()


@dataclass
class WorkLoopData:
    """Measured work loops: t (nt,), phases (10,), L (nt, 10) in L0 (NaN where not recorded),
    F (nt, 10) in mN/mm²; ``Lfit`` the sinusoid fitted to the recorded lengths."""

    path: str
    t: np.ndarray
    phases: np.ndarray
    L: np.ndarray
    F: np.ndarray
    Lbar: np.ndarray = None
    amp: np.ndarray = None
    length_dt: float = None     #: spacing of the recorded length samples (s)
    length_rms: float = None    #: RMS misfit of the sinusoid to the recorded lengths (L0)

    def length_times(self):
        """Times of the recorded length samples (first rows of L)."""
        return self.t[0] + np.arange(self.t.size) * self.length_dt

    def length(self, i, t=None):
        t = self.t if t is None else t
        return self.Lbar[i] + self.amp[i] * np.cos(2 * np.pi * FREQ * (t - self.phases[i]))

    def length_rate(self, i, t=None):
        t = self.t if t is None else t
        return -2 * np.pi * FREQ * self.amp[i] * np.sin(2 * np.pi * FREQ * (t - self.phases[i]))

    def work(self, i, L0_mm=L0_MM):
        """(net, positive, negative) measured work of phase i, with dL/dt from the fitted sinusoid."""
        return loop_work(self.F[:, i], self.length_rate(i) * L0_mm, self.t)


def load_williams(path=None) -> WorkLoopData:
    """Read a measured work-loop CSV (columns t_s, L_phiX, F_phiX; see lampreyib/data/README.md).

    ``path``: the file; default :func:`default_data_path` ($LAMPREYIB_WILLIAMS_DATA if set, else
    the data shipped with the package)."""
    path = Path(path).expanduser() if path is not None else default_data_path()
    if not path.exists():
        raise FileNotFoundError(f"measured work-loop data not found at {path}")
    try:
        import csv
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise LampreyError(f"cannot read {path}: {exc}") from None
    if not rows or "t_s" not in rows[0]:
        raise LampreyError(f"{path} is not a work-loop file: no header with a 't_s' column")
    head = rows[0]
    fcols = [(i, h) for i, h in enumerate(head) if h.startswith("F_phi")]
    if not fcols:
        raise LampreyError(f"{path} is malformed: no F_phi… force columns")
    try:
        phases = np.array([float(h[len("F_phi"):]) for _, h in fcols])
    except ValueError:
        raise LampreyError(f"{path} is malformed: cannot read the phase in a column name") from None
    lcols = []
    for ph in [h[len("F_phi"):] for _, h in fcols]:
        if f"L_phi{ph}" not in head:
            raise LampreyError(f"{path} is malformed: column L_phi{ph} is missing")
        lcols.append(head.index(f"L_phi{ph}"))
    body = [r for r in rows[1:] if any(c.strip() for c in r)]

    def num(cell, ln, col, allow_blank):
        cell = cell.strip()
        if cell == "" and allow_blank:
            return np.nan
        try:
            v = float(cell)
        except ValueError:
            raise LampreyError(f"{path} is malformed: row {ln}, column {col!r} holds {cell!r}") from None
        if not math.isfinite(v):
            raise LampreyError(f"{path} is malformed: row {ln}, column {col!r} is not finite")
        return v

    ti = head.index("t_s")
    t, L, F = [], [], []
    for ln, r in enumerate(body, start=2):
        if len(r) < len(head):
            raise LampreyError(f"{path} is malformed: row {ln} has {len(r)} fields, the header has {len(head)}")
        t.append(num(r[ti], ln, "t_s", False))
        L.append([num(r[j], ln, head[j], True) for j in lcols])
        F.append([num(r[j], ln, h, False) for j, h in fcols])
    t, L, F = np.array(t), np.array(L), np.array(F)
    if t.size < 10 or np.any(np.diff(t) <= 0):
        raise LampreyError(f"{path} is malformed: t_s must increase over at least 10 rows")
    d = WorkLoopData(str(path), t, phases, L, F)
    # The sinusoid that fits the recorded lengths: L = Lbar + amp cos(2π(t − φ)), phase known.
    # The recorded length samples may be spaced like the force rows or twice as far apart (in
    # sines_1hz.csv the 101 length samples span the whole 1-s cycle at 10 ms); the spacing that
    # fits a 1-Hz sinusoid better is used and kept in ``length_dt``.
    d.Lbar, d.amp = np.empty(phases.size), np.empty(phases.size)
    best = None
    for scale in (1.0, 2.0):
        pars, res = [], 0.0
        for i, ph in enumerate(phases):
            ok = np.isfinite(L[:, i])
            if ok.sum() < 3:
                raise LampreyError(f"{path} is malformed: fewer than 3 length samples for phase {ph}")
            tl = (t[ok] - t[0]) * scale + t[0]
            A = np.column_stack([np.ones(ok.sum()), np.cos(2 * np.pi * FREQ * (tl - ph))])
            coef, *_ = np.linalg.lstsq(A, L[ok, i], rcond=None)
            res += float(np.sum((A @ coef - L[ok, i]) ** 2))
            pars.append(coef)
        if best is None or res < best[0]:
            best = (res, scale, pars)
    res, scale, pars = best
    d.length_dt = scale * float(t[1] - t[0])
    d.length_rms = float(np.sqrt(res / np.isfinite(L).sum()))
    for i, (lb, am) in enumerate(pars):
        d.Lbar[i], d.amp[i] = lb, am
    return d


# --------------------------------------------------------------------------- Fig. 4 comparison
def _stride_for(dt, data_dt):
    s = data_dt / dt
    if abs(s - round(s)) > 1e-6:
        raise LampreyError(f"dt = {dt:g} must divide the data sampling interval {data_dt:g}")
    return int(round(s))


def model_at_data(data: WorkLoopData, code="VLWσ", params=None, dt=2.5e-5):
    """Model Pc at the data's sample times for each of its phases: (nt, nphase)."""
    data_dt = float(data.t[1] - data.t[0])
    stride = _stride_for(dt, data_dt)
    cycles = data.t[-1] - data.t[0]
    c, p = parse_code(code), _params(params)
    tt, L, V, u = protocol_inputs(data.phases, dt, cycles)
    state = initial_state(data.phases.size)
    rec = _run(state, L, V, u, dt, p, c, stride=stride)
    return rec[: data.t.size, 0, :]


def fig4_table(code="VLWσ", params=None, data=None, dt=2.5e-5, phases=PHASES):
    """Per-phase peak force (mN/mm²), net work (mN/mm²·mm) and, with data, the RMS error.

    Keys: phases, model_peak, model_work, and with data data_peak, data_work, rms.
    """
    p = _params(params)
    out = {"code": parse_code(code).name, "lc0": p.lc0, "P0": p.P0, "dt": dt}
    if data is not None:
        phases = data.phases
    trs = work_loops(phases, code, p, dt)
    out["phases"] = [float(x) for x in phases]
    out["model_peak"] = [float(tr.force.max()) for tr in trs]
    out["model_work"] = [tr.work()[0] for tr in trs]
    if data is not None:
        Pc = model_at_data(data, code, p, dt)
        out["data"] = data.path
        out["data_peak"] = [float(x) for x in data.F.max(axis=0)]
        out["data_work"] = [data.work(i)[0] for i in range(data.phases.size)]
        out["rms"] = [float(np.sqrt(np.mean((p.P0 * Pc[:, i] - data.F[:, i]) ** 2)))
                      for i in range(data.phases.size)]
        out["rms_all"] = float(np.sqrt(np.mean((p.P0 * Pc - data.F) ** 2)))
    return out


def compare_lc0_P0(data, code="VLWσ", dt=2.5e-5):
    """Overall RMS error (mN/mm²) of Table 1 against the data for the four (lc0, P0) pairs."""
    res = []
    for lc0 in (LC0_TABLE1, LC0_SCRIPT):
        for P0 in (P0_TABLE1, P0_SCRIPT):
            p = TABLE1.replace(lc0=lc0, P0=P0)
            Pc = model_at_data(data, code, p, dt)
            res.append({"lc0": lc0, "P0": P0, "rms": float(np.sqrt(np.mean((P0 * Pc - data.F) ** 2)))})
    return res


# --------------------------------------------------------------------------- the fit
@dataclass
class FitResult:
    """Outcome of :func:`fit`: fitted parameters, the residual and the cost of getting there."""

    params: MuscleParams
    names: tuple
    x0: dict
    values: dict
    rms: float          # RMS force error, mN/mm²
    cost: float         # least_squares cost (½ Σ r², r in units of P0)
    nfev: int
    wall_s: float
    success: bool
    message: str


def fit(data=None, code="VLWσ", params=None, start=None, names=FIT_NAMES, dt=2.5e-5,
        traces=None, phases=None, P0=None, max_nfev=200, xtol=1e-8):
    """Least-squares fit of ``names`` (default k1, k2, k30, k40, km1, km2, ms, ds) to the ten
    work-loop force traces at once (scipy.optimize.least_squares, trust-region reflective).

    data: measured :class:`WorkLoopData` (default: loaded from the default path); or give
    ``traces`` (nt, nphase) of force in mN/mm² sampled at ``data``-like times ``t`` through a
    WorkLoopData made by :func:`synthetic_data`. ``params``: the values of everything not
    fitted (default TABLE1). ``start``: dict of initial values (default: those in params).
    Every fitted parameter is bounded below by ``LOWER`` (0 for the rate constants; a small
    positive mass and damping, so that the series element stays a well-posed ODE that forward
    Euler at dt = 2.5e-5 s resolves) and unbounded above; the search works in units of the
    starting values.
    """
    from scipy.optimize import least_squares

    if data is None:
        data = load_williams()
    p = _params(params)
    if P0 is not None:
        p = p.replace(P0=P0)
    names = tuple(names)
    for n in names:
        if n not in PARAM_NAMES:
            raise LampreyError(f"cannot fit unknown parameter {n!r}")
    x0 = {n: getattr(p, n) for n in names}
    if start:
        bad = [k for k in start if k not in names]
        if bad:
            raise LampreyError(f"start values given for parameters that are not fitted: {bad}")
        x0.update(start)
    for n, v in x0.items():
        if not (math.isfinite(v) and v > 0):
            raise LampreyError(f"start value of {n} must be positive and finite, got {v}")
    lower = np.array([LOWER.get(n, 0.0) for n in names])
    target = data.F / p.P0
    c = parse_code(code)
    data_dt = float(data.t[1] - data.t[0])
    stride = _stride_for(dt, data_dt)
    _, L, V, u = protocol_inputs(data.phases, dt, data.t[-1] - data.t[0])
    base = p.as_array()
    idx = [PARAM_NAMES.index(n) for n in names]
    nrec = data.t.size
    rec = np.empty(((L.shape[0] - 1) // stride + 1, len(TRACE_VARS), data.phases.size))

    def resid(x):
        pv = base.copy()
        pv[idx] = x
        state = initial_state(data.phases.size)
        _muscle.integrate(state, L, V, u, float(dt), pv, c.flags, c.spring, rec, stride)
        r = (rec[:nrec, 0, :] - target).ravel()
        if not np.all(np.isfinite(r)):
            return np.full_like(r, 1e3)
        return r

    t0 = time.perf_counter()
    xs = np.array([x0[n] for n in names])
    sol = least_squares(resid, np.maximum(xs, lower), method="trf", x_scale=np.abs(xs),
                        bounds=(lower, np.inf), diff_step=1e-7, xtol=xtol, ftol=1e-12, gtol=1e-12,
                        max_nfev=max_nfev)
    wall = time.perf_counter() - t0
    vals = {n: float(v) for n, v in zip(names, sol.x)}
    fitted = p.replace(**vals)
    r = resid(sol.x)
    return FitResult(params=fitted, names=names, x0=x0, values=vals,
                     rms=float(np.sqrt(np.mean((r * p.P0) ** 2))), cost=float(sol.cost),
                     nfev=int(sol.nfev), wall_s=wall, success=bool(sol.success), message=str(sol.message))


def synthetic_data(params=None, code="VLWσ", noise=0.7, seed=0, dt=2.5e-5, data_dt=0.005):
    """Work loops made by the model itself (plus Gaussian noise of ``noise`` mN/mm²),
    sampled like the measured data; the fit's recovery test uses them."""
    p = _params(params)
    nt = int(round(1.0 / data_dt)) + 1
    t = np.arange(nt) * data_dt
    phases = np.array(PHASES)
    d = WorkLoopData("synthetic", t, phases, np.full((nt, phases.size), np.nan), np.zeros((nt, phases.size)))
    d.Lbar, d.amp = np.full(phases.size, LBAR), np.full(phases.size, AMP)
    Pc = model_at_data(d, code, p, dt)
    rng = np.random.default_rng(seed)
    d.F = p.P0 * Pc + noise * rng.standard_normal(Pc.shape)
    d.L = np.column_stack([d.length(i) for i in range(phases.size)])
    return d


def fit_multistart(data=None, n_starts=6, factor=2.0, seed=0, **kw):
    """Run :func:`fit` from ``n_starts`` starting points: Table 1 itself and Table 1 with each
    fitted value multiplied by a log-uniform random factor in [1/factor, factor].

    Returns (results, summary); summary holds, per parameter, the mean, the relative spread
    (max − min)/mean over the starts and the range of the residual.
    """
    if data is None:
        data = load_williams()
    if n_starts < 1:
        raise LampreyError(f"n_starts must be >= 1, got {n_starts}")
    names = tuple(kw.pop("names", FIT_NAMES))
    base = _params(kw.pop("params", None))
    rng = np.random.default_rng(seed)
    results = []
    for k in range(n_starts):
        start = None if k == 0 else {
            n: getattr(base, n) * float(np.exp(rng.uniform(-np.log(factor), np.log(factor)))) for n in names}
        results.append(fit(data, params=base, start=start, names=names, **kw))
    vals = np.array([[r.values[n] for n in names] for r in results])
    mean = vals.mean(axis=0)
    spread = (vals.max(axis=0) - vals.min(axis=0)) / np.where(mean != 0, np.abs(mean), 1.0)
    rms = np.array([r.rms for r in results])
    summary = {
        "names": list(names),
        "mean": {n: float(v) for n, v in zip(names, mean)},
        "rel_spread": {n: float(v) for n, v in zip(names, spread)},
        "abs_spread": {n: float(v) for n, v in zip(names, vals.max(axis=0) - vals.min(axis=0))},
        "rms_min": float(rms.min()), "rms_max": float(rms.max()),
        "wall_s_mean": float(np.mean([r.wall_s for r in results])),
        "n_starts": n_starts,
    }
    return results, summary


def energetics(phases=PHASES, code="VLWσ", params=None, dt=2.5e-5, omegas=(0.2,), L0_mm=L0_MM):
    """Work-loop energetics of one segment per phase (Fig. 4 protocol, one cycle).

    Returns a dict: phases, W_pos, W_neg, W_net (mN/mm²·mm, i.e. mJ per mm³ of muscle ×10⁻³…
    in the units of the data's README) and ``cost[omega]``: W+ + ω|W−| per phase.
    """
    trs = work_loops(phases, code, params, dt)
    w = np.array([tr.work(L0_mm) for tr in trs])
    out = {"code": parse_code(code).name, "phases": [float(tr.phase) for tr in trs],
           "W_net": w[:, 0].tolist(), "W_pos": w[:, 1].tolist(), "W_neg": w[:, 2].tolist(),
           "cost": {}}
    for om in omegas:
        out["cost"][float(om)] = metabolic_cost(w[:, 1], w[:, 2], om).tolist()
    return out

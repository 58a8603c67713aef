"""The lamprey swimmer: body + muscles + fluid, one coupled step (paper §2.2-2.3).

:class:`Swimmer` builds, from a :class:`lampreyib.config.SwimmerConfig`, the body
(:mod:`lampreyib.body`), one muscle segment per active lateral link on each side
(:class:`lampreyib.muscle.MuscleBank`, both sides in one bank), the activation wave
(:mod:`lampreyib.activation`) and the periodic fluid with the IB integrator
(:mod:`lampreyib.ibsolver`). Each step, at the IB predictor positions X^{n+½}:

1. every muscle link's length L_i and rate dL_i/dt (from the interpolated node velocities)
   are scaled by its rest length L0_i and passed with the stimulus u_i(t) to the muscle
   kernel, which returns Pc_i and advances the muscle state by dt (forward Euler);
2. the muscle tension Fmax·taper_i·Pc_i is added along link i, pulling its two end nodes
   together (equal and opposite: the swimmer stays force- and torque-free);
3. the structure forces are spread to the fluid, which is advanced, and the nodes move with
   the interpolated velocity.

With ``numerics.scheme = "implicit"`` (lampreyib.implicit) steps 1–2 are taken at the step's
own midpoint and mean velocity instead, linearised about the predictor (the links' tangent
stiffness, the spine's bending, each muscle's ∂T/∂L and ∂T/∂(dL/dt) through the rate smoothing
and filter) and solved with the fluid; the muscles advance once per step with the final length
and rate, the tension applied is the kernel's there (to 1e-3 Fmax), and the work below is
integrated with that tension and rate.

The work of every segment, −F_i·dL_i/dt, is integrated every step into cumulative positive
and negative parts (exact energetics at any output rate). A second split, at the length rate
the muscles see (smoothed and filtered, see :class:`lampreyib.config.NumericsConfig`), is
recorded beside it (``W_pos_mrate``, ``W_neg_mrate``): it leaves out the grid-scale jitter of
the raw rate, but the filter's delay shifts its net work. The swimmer implements the model
protocol of :mod:`lampreyib.simulation` (step, state_dict/load_state, outputs).
"""
from __future__ import annotations

import numpy as np
from scipy.fft import next_fast_len

from . import activation as act
from .body import BodyConfig, SpacingRegulariser, SpineBending, build_body, cross_section_pairs, filament_filter
from .codes import parse_code
from .config import SwimmerConfig
from .errors import LampreyError
from .fluid import FluidSolver, Grid
from .ibsolver import IBIntegrator, SectionCoupling, WidthCoupling, damped_dt_limit, stiffness_dt_limit
from .muscle import TABLE1


def fft_rows(n):
    """The number of grid rows for a domain n cells high: the smallest even number ≥ n whose
    factors are 2, 3 and 5 only (fast for the FFTs; even for the MAC grid's Nyquist row).
    (An odd fast size is not made even by adding 1: 625 + 1 = 2 · 313 is slow.)"""
    ny = next_fast_len(max(2, int(round(n))), real=True)
    while ny % 2:
        ny = next_fast_len(ny + 1, real=True)
    return ny


#: the swimmer's own arrays saved in its state (beside the integrator's and the muscles')
_STATE_ARRAYS = ("force", "dLdt", "W_pos", "W_neg", "W_pos_mrate", "W_neg_mrate", "_Vm", "_Lm", "_u")


class Swimmer:
    def __init__(self, config: SwimmerConfig, check_dt=True):
        config.validate()
        self.config = config
        self.code = parse_code(config.code)
        try:
            self.body = build_body(BodyConfig(**config.body))
        except TypeError as exc:
            raise LampreyError(f"bad body configuration: {exc}") from None
        b = self.body
        L = b.length
        fc = config.fluid
        h = fc.Lx_L * L / fc.nx
        # the nearest FFT-friendly height at or above Ly (a prime factor like 103 in 206 would
        # make every transform several times slower)
        self.grid = Grid(int(fc.nx), fft_rows(fc.Ly_L * L / h), h)
        # place the straight body: head at head_x_L·L, on the centre line of the domain
        X = b.structure.X.copy()
        X[:, 0] += fc.head_x_L * L - X[:, 0].min()
        X[:, 1] += 0.5 * self.grid.Ly - np.mean(X[:, 1])
        self.X0 = X
        eps = float(config.numerics.perturb_nodes_h)
        if eps > 0:   # an ensemble member: every node displaced by a Gaussian of eps·h (numerics.perturb_*)
            rng = np.random.default_rng(int(config.numerics.perturb_seed))
            X = X + (eps * h) * rng.standard_normal(X.shape)
        s = b.structure
        ac = config.activation
        wave = act.ActivationWave(length=L, period=ac.period, duty=ac.duty, vact=ac.v_act_Ls,
                                  passive=b.config.head_passive)
        self.params = TABLE1.replace(**config.muscle)
        self.drive = act.MuscleDrive(b, self.code, wave, Fmax=ac.Fmax, params=self.params)
        self.bank = self.drive.bank
        self.Fmax = self.drive.Fmax
        self.ramp = float(ac.ramp_cycles) * ac.period
        d = self.drive
        self.muscle_links = d.links[d.active_index]
        self.L0 = d.L0[d.active_index]
        self.taper = d.taper[d.active_index]
        self.s_muscle = d.s[d.active_index]
        self.side = d.side[d.active_index]
        self.dt = float(config.numerics.dt)
        self.tau_v = float(config.numerics.muscle_rate_filter_s)
        self.beta = float(config.numerics.link_damping_s)
        # along-body Gaussian smoothing of the muscles' rate: one matrix per side, rows sum to 1
        sig = float(config.numerics.muscle_rate_smooth_h) * h
        self._smooth = None
        if sig > 0:
            n_a = self.s_muscle.size
            S = np.zeros((n_a, n_a))
            for sd in np.unique(self.side):
                idx = np.flatnonzero(self.side == sd)
                ds_ = self.s_muscle[idx][:, None] - self.s_muscle[idx][None, :]
                w = np.exp(-0.5 * (ds_ / sig) ** 2)
                w[np.abs(ds_) > 5 * sig] = 0.0   # the Gaussian beyond 5σ (< 4e-6): a banded matrix
                S[np.ix_(idx, idx)] = w / w.sum(axis=1, keepdims=True)
            from scipy.sparse import csr_matrix

            self._smooth = csr_matrix(S)
        self._cK = self.beta * b.structure.link_K
        c_sp = float(config.numerics.lateral_spacing_c)
        self.spacing = SpacingRegulariser(b, c_sp) if c_sp > 0 else None
        c_sb = float(config.numerics.spine_bending_c)
        self.bending = SpineBending(b, c_sb) if c_sb > 0 else None
        if 0 < self.tau_v < self.dt:
            raise LampreyError(f"numerics.muscle_rate_filter_s = {self.tau_v:g} s must be 0 or at least dt = {self.dt:g} s")
        sig_f = float(config.numerics.filament_smooth_h)
        if not (sig_f >= 0 and np.isfinite(sig_f)):
            raise LampreyError(f"numerics.filament_smooth_h = {sig_f!r} must be ≥ 0 and finite")
        self.node_filter = filament_filter(b, sig_f * h) if sig_f > 0 else None
        cw = float(config.numerics.coupling_width)
        if cw == 0.0:   # the fluid sees the spine alone, the sections rigid
            # the couple and the turn over about a cell of spine either side (reach ≈ h / node spacing)
            reach = max(1, int(round(h / (0.5 * b.ds))))
            self.node_filter = SectionCoupling(*cross_section_pairs(b), b.midline.size, reach=reach)
        elif cw != 1.0:
            self.node_filter = WidthCoupling(*cross_section_pairs(b), cw)
        self.scheme = config.numerics.scheme
        implicit = self.scheme == "implicit"
        # the stiff-link check before the fluid's FFT plans are made (minutes on a large grid)
        if check_dt:
            # the links' explicit damping (numerics.link_damping_s) lowers the limit: damped_dt_limit
            dt_c, _ = stiffness_dt_limit(self.grid, s, X, rho=fc.rho, kind=fc.kernel,
                                         extra_K=None if self.bending is None else self.bending.stiffness_matrix(),
                                         node_filter=self.node_filter)
            self.dt_limit = damped_dt_limit(dt_c, self.beta)
            if self.dt >= self.dt_limit and not implicit:   # the implicit step is not held to it
                damp = (f" with the link damping {self.beta:g} s (without it {dt_c:.3g} s)" if self.beta > 0 else "")
                raise LampreyError(
                    f"unstable configuration: dt = {self.dt:g} s is at or above the stiff-link stability limit "
                    f"{self.dt_limit:.3g} s of this body on this grid (h = {h:.4g} cm){damp}; use dt ≤ "
                    f"{0.8 * self.dt_limit:.3g} s")
        else:
            self.dt_limit = None
        if implicit:
            from types import SimpleNamespace

            self._bendK = None if self.bending is None else self.bending.stiffness_matrix()
            self._blocks = None
            #: the muscle tension applied may differ from the kernel's at the step's final length and
            #: rate by this fraction of Fmax before the step is linearised again there (lampreyib.implicit)
            self._refine_tol = 1e-3
            lin = SimpleNamespace(linearize=self._linearize, commit=self._commit, refine=self._refine, free=True)
        fluid = FluidSolver(self.grid, rho=fc.rho, mu=fc.mu, kappa=fc.kappa, fft=fc.fft)
        self.ib = IBIntegrator(fluid, s, X=X, kind=fc.kernel, force_fn=self._forces,
                               max_cfl=config.numerics.max_cfl, max_strain=config.numerics.max_strain,
                               node_filter=self.node_filter, scheme=self.scheme,
                               linearization=lin if implicit else None)
        #: (implicit) the largest difference between the muscle tension applied (linear in the
        #: step's rate and length change) and the muscle kernel's at the final rate and length, over
        #: the muscles and the run so far, relative to Fmax: nonzero only where a muscle's
        #: force-velocity or force-length factor passed a kink or a clip within a step
        self.muscle_linearization_error = 0.0
        n = self.muscle_links.size
        self._Lm = np.zeros(n)
        self._Vm = np.zeros(n)
        self._u = np.zeros(n)
        self.force = np.zeros(n)        # muscle force at the last step, dyn per unit depth
        self.dLdt = np.zeros(n)         # dimensional link rate at the last step, cm/s
        self.W_pos = np.zeros(n)        # cumulative positive work per segment, erg per unit depth
        self.W_neg = np.zeros(n)        # (split by sign at each step's link rate)
        self.W_pos_mrate = np.zeros(n)  # the same split at the length rate the muscles see
        self.W_neg_mrate = np.zeros(n)

    # -- the physics of one step ---------------------------------------------------------
    def _add_work(self):
        """Add this step's work −F·dL/dt·Δt of every segment to its cumulative positive and
        negative parts, split at the step's link rate (``dLdt``) and at the rate the muscles see
        (``_Vm``), with the step's muscle force (``force``)."""
        fdt = self.force * self.dt
        p = -fdt * self.dLdt
        self.W_pos += np.maximum(p, 0.0)
        self.W_neg += np.minimum(p, 0.0)
        p = -fdt * (self._Vm * self.L0)
        self.W_pos_mrate += np.maximum(p, 0.0)
        self.W_neg_mrate += np.minimum(p, 0.0)

    def _forces(self, t, X, V):
        d = self.drive
        self._Lm, V_rel = d.inputs(X, V)
        V_m = V_rel if self._smooth is None else self._smooth @ V_rel
        if self.tau_v > 0:   # low-pass filter of the rate the muscle sees (see NumericsConfig)
            self._Vm += (self.dt / self.tau_v) * (V_m - self._Vm)
        else:
            self._Vm[:] = V_m
        self._u = d.stimulus(t)
        Pc = self.bank.step(self._Lm, self._Vm, self._u, self.dt)
        if self.ramp > 0:
            Pc = Pc * min(1.0, t / self.ramp)
        self.force[:] = d.muscle_force(Pc)
        np.multiply(V_rel, self.L0, out=self.dLdt)
        # Work W = −∫ F dL/dt dt per segment, split into its positive and negative parts at each
        # step. The raw rate of a link a fifth of a cell long carries grid-scale jitter, which
        # cancels in the net work but adds to both parts; the split at the rate the muscles see
        # (smoothed along the side and low-passed) leaves it out, but the filter's delay moves
        # its net work. Both are recorded; the analysis uses the first (its net work is exact).
        self._add_work()
        T = d.link_tension(Pc)
        if self.beta > 0:
            T = T + self._cK * self.ib.structure.link_rates(X, V)
        if self.spacing is not None:
            T = T + self.spacing.tension(X)
        F = self.ib.structure.forces(X, link_tension=T)
        if self.bending is not None:
            self.bending.add_forces(X, F)
        return F

    # -- the implicit step's linearisation (numerics.scheme = 'implicit', lampreyib.implicit) --
    def _muscle_slopes(self, Lm, Vm):
        """∂Pc/∂L and ∂Pc/∂V of the muscle kernel at its current state (inputs in units of L0
        and L0/s): Pc = λ(lc) α(vc) Caf with lc = L − ls, vc = V − vs (MODEL.md §1); the slope of
        a factor is 0 where it is clipped or its dependence is off."""
        p = self.params
        c = self.code
        ls, vs, Caf = self.bank.state[0], self.bank.state[1], self.bank.state[3]
        lc = Lm - ls
        vc = Vm - vs
        if c.L:
            lam_n = 1.0 + p.lambda2 * (lc - p.lc0) ** 2
            lam = np.clip(lam_n, p.lambda_min, p.lambda_max)
            dlam = np.where((lam_n > p.lambda_min) & (lam_n < p.lambda_max), 2.0 * p.lambda2 * (lc - p.lc0), 0.0)
        else:
            lam, dlam = np.ones_like(lc), np.zeros_like(lc)
        if c.V:
            a_n = np.where(vc <= 0, 1.0 + p.alpha_m * vc, 1.0 + p.alpha_p * vc)
            alpha = np.clip(a_n, p.alpha_min, p.alpha_max)
            dal = np.where((a_n > p.alpha_min) & (a_n < p.alpha_max), np.where(vc <= 0, p.alpha_m, p.alpha_p), 0.0)
        else:
            alpha, dal = np.ones_like(vc), np.zeros_like(vc)
        return dlam * alpha * Caf, lam * dal * Caf

    def _linearize(self, t, X, V, dt):
        """The forces at X (the predictor X^{n+½}) with the node velocities V, and
        D = (Δt/2) 𝒦 + 𝒞 (𝒦 = −∂F/∂X, 𝒞 = −∂F/∂V), without advancing the muscles
        (lampreyib.implicit). A muscle link's tension T(L, dL/dt) enters 𝒦 as a spring of
        stiffness ∂T/∂L along the link (beside its tension's geometric stiffness) and 𝒞 as a
        damper ∂T/∂(dL/dt) along it, through the rate smoothing and filter where they are on;
        the link damping is a damper along every link. Returns (F₀, D, D_pc), D_pc the same
        matrix in factors (lampreyib.implicit.FactoredSum) for the preconditioner, or a function
        that makes them."""
        from . import _muscle
        from .implicit import LinkBlocks

        d = self.drive
        st = self.ib.structure
        N = st.n_nodes
        if self._blocks is None:
            self._blocks = LinkBlocks(st.link_a, st.link_b, N, extra=self._bendK)
        Lm, V_rel = d.inputs(X, V)
        V_m = V_rel if self._smooth is None else self._smooth @ V_rel
        f = self.dt / self.tau_v if self.tau_v > 0 else 1.0
        Vm = self._Vm + f * (V_m - self._Vm) if self.tau_v > 0 else np.array(V_m, dtype=np.float64)
        Vm = np.ascontiguousarray(Vm)
        u = d.stimulus(t).copy()
        bk = self.bank
        Pc = np.empty(bk.n)
        _muscle.step(bk.state.copy(), Lm, Vm, u, self.dt, bk._p, bk._flags, bk._spring, Pc)   # on a copy
        dPdL, dPdV = self._muscle_slopes(Lm, Vm)
        r = min(1.0, t / self.ramp) if self.ramp > 0 else 1.0
        scale = d._scale * r
        T = d.link_tension(Pc * r).copy()
        if self.beta > 0:
            T = T + self._cK * st.link_rates(X, V)
        if self.spacing is not None:
            T = T + self.spacing.tension(X)
        F = st.forces(X, link_tension=T)
        if self.bending is not None:
            self.bending.add_forces(X, F)
        n, L = self._blocks.directions(X)
        # a tension-only link's slope: K where it is not slack by more than a relative 1e-8 (the
        # force itself is exact; the slope is the linearisation's choice, and _refine corrects it
        # where the step crossed the rest length by more). Exactly at rest the lateral links'
        # lengths differ from their rest lengths by round-off only: with the slope switching
        # between 0 and K from step to step at random, the step's linear model changed every
        # step, round-off grew (tenfold in 0.05 s on L/137) and the preconditioner went stale.
        to = np.flatnonzero(st.link_kind == 1)
        Keff = st.link_K.copy()
        Keff[to[L[to] < st.link_R[to] * (1.0 - 1e-8)]] = 0.0
        ratio = np.divide(st.link_R, L, out=np.zeros_like(L), where=L > 0)
        # within that band the link is a linear spring in the force too (a compression of at most
        # 1e-8 of its rest length resisted, K·1e-8·R at most), so that near rest the step's model
        # is exactly linear
        band = to[(L[to] < st.link_R[to]) & (Keff[to] > 0)]
        if band.size:
            Tb = np.zeros(st.n_links)
            Tb[band] = st.link_K[band] * (L[band] - st.link_R[band])
            F += st.forces(X, link_tension=Tb) - st.forces(X)
        tl = np.divide(T, L, out=np.zeros_like(L), where=L > 0)
        half = 0.5 * dt
        c_par = half * Keff
        if self.beta > 0:
            c_par += self._cK
        self._lin = {"X": X, "Lm": Lm, "V_rel": V_rel, "Vm": Vm, "u": u, "Tm": scale * Pc,
                     "TL": scale * dPdL / self.L0,   # ∂T/∂L of each muscle, dyn/cm per cm
                     "TV": scale * dPdV,             # ∂T/∂V_m, V_m in L0/s
                     "n": n, "nm": n[d._links_a], "f": f, "scale": scale, "half": half, "c_par": c_par,
                     "c_perp": half * (Keff * (1.0 - ratio) + tl), "N": N,
                     # the tension-only links: their extension and tension at X, and slope
                     "to": to, "to_ext": L[to] - st.link_R[to],
                     "to_T": st.link_K[to] * np.where(Keff[to] > 0, L[to] - st.link_R[to], 0.0),
                     "to_K": Keff[to], "to_ratio": ratio[to]}
        D, D_pc = self._muscle_D()
        return F, D, D_pc

    def _muscle_D(self):
        """D and its factored form from the linearisation in self._lin (its muscle slopes TL, TV)."""
        from scipy.sparse import diags, identity
        from scipy.sparse.linalg import LinearOperator

        from .implicit import FactoredSum, link_gradient

        c = self._lin
        d = self.drive
        ma, ia, ib, nm, N = d._links_a, d._ia, d._ib, c["nm"], c["N"]
        f, TV = c["f"], c["TV"]
        c_par = c["c_par"].copy()
        c_par[ma] += c["half"] * c["TL"] + f * TV / self.L0
        D_links = self._blocks.matrix(c["n"], c_par, c["c_perp"], extra_scale=c["half"])
        if self._smooth is None or not np.any(TV):
            return D_links, D_links
        S = self._smooth
        w = f * TV / self.L0

        def D_pc():
            # the damper through the smoothing, C = G diag(f T_V) S diag(1/L0) Gᵀ, less the part
            # S → I already in D_links (made only where the preconditioner is rebuilt)
            return FactoredSum(D_links, [(link_gradient(c["X"], ia, ib, N),
                                          diags(f * TV) @ (S - identity(S.shape[0], format="csr")) @ diags(1.0 / self.L0))])

        def matvec(x):
            y = D_links @ x
            x = x.reshape(-1, 2)
            rate = np.einsum("ij,ij->i", nm, x[ib] - x[ia])
            q = w * (S @ rate - rate)
            y = y.reshape(-1, 2)
            for k in range(2):
                y[:, k] += np.bincount(ib, q * nm[:, k], minlength=N) - np.bincount(ia, q * nm[:, k], minlength=N)
            return y.ravel()

        return LinearOperator(D_links.shape, matvec=matvec, dtype=np.float64), D_pc

    def _final_inputs(self, dX, W):
        """The muscles' length (L0) and the rate they see (L0/s) at the step's end, for the node
        displacement dX from X^{n+½} and the velocity change W; and the length change (cm) and
        the links' raw rate (L0/s)."""
        c = self._lin
        ia, ib, nm = self.drive._ia, self.drive._ib, c["nm"]
        dL = np.einsum("ij,ij->i", nm, dX[ib] - dX[ia])
        V_rel_f = c["V_rel"] + np.einsum("ij,ij->i", nm, W[ib] - W[ia]) / self.L0
        V_m = V_rel_f if self._smooth is None else self._smooth @ V_rel_f
        Vm_f = self._Vm + c["f"] * (V_m - self._Vm) if self.tau_v > 0 else np.array(V_m, dtype=np.float64)
        return np.ascontiguousarray(c["Lm"] + dL / self.L0), np.ascontiguousarray(Vm_f), dL, V_rel_f

    def _refine(self, W):
        """(lampreyib.implicit) The tensions of the solved step against the model's at the same
        final length and rate: None where they agree to ``_refine_tol`` × Fmax; else the
        linearisation again about the solved step (a semi-smooth Newton step), as the force
        change at W = 0 and the new D. Two kinds of tension have kinks: the muscles'
        (the force–velocity factor at vc = 0, and its clips; against the kernel's tension at the
        final length and rate) and the tension-only links' (at their rest length)."""
        from . import _muscle

        c = self._lin
        W = W.reshape(-1, 2)
        dX = c["half"] * W
        Lf, Vf, dL, _ = self._final_inputs(dX, W)
        bk = self.bank
        Pc = np.empty(bk.n)
        _muscle.step(bk.state.copy(), Lf, Vf, c["u"], self.dt, bk._p, bk._flags, bk._spring, Pc)
        Tk = c["scale"] * Pc
        dVm = Vf - c["Vm"]
        T_lin = c["Tm"] + c["TL"] * dL + c["TV"] * dVm
        st = self.ib.structure
        to = c["to"]
        n_to = c["n"][to]
        a_to, b_to = st.link_a[to], st.link_b[to]
        dL_to = np.einsum("ij,ij->i", n_to, dX[b_to] - dX[a_to])
        K_to = st.link_K[to]
        T_to = K_to * np.maximum(c["to_ext"] + dL_to, 0.0)          # the true tension at the final length
        e_to = np.abs(T_to - (c["to_T"] + c["to_K"] * dL_to))
        tol = self._refine_tol * max(self.Fmax, 1e-300)
        bad_m = T_lin.size and np.max(np.abs(Tk - T_lin)) > tol
        bad_t = e_to.size and np.max(e_to) > tol
        if not (bad_m or bad_t):
            return None
        N = c["N"]
        dF = np.zeros((N, 2))
        if bad_m:
            dPdL, dPdV = self._muscle_slopes(Lf, Vf)
            TL = c["scale"] * dPdL / self.L0
            TV = c["scale"] * dPdV
            Tm = Tk - TL * dL - TV * dVm            # the new model's tension at W = 0
            dT = Tm - c["Tm"]
            ia, ib, nm = self.drive._ia, self.drive._ib, c["nm"]
            for k in range(2):   # a tension along each link: +T n on node a, −T n on node b
                dF[:, k] += np.bincount(ia, dT * nm[:, k], minlength=N) - np.bincount(ib, dT * nm[:, k], minlength=N)
            c["Tm"], c["TL"], c["TV"] = Tm, TL, TV
        if bad_t:
            K_new = np.where(c["to_ext"] + dL_to >= 0.0, K_to, 0.0)
            T0 = T_to - K_new * dL_to               # the new model's tension at W = 0
            dT = T0 - c["to_T"]
            for k in range(2):
                dF[:, k] += np.bincount(a_to, dT * n_to[:, k], minlength=N) - np.bincount(b_to, dT * n_to[:, k], minlength=N)
            dK = K_new - c["to_K"]
            c["c_par"][to] += c["half"] * dK
            c["c_perp"][to] += c["half"] * dK * (1.0 - c["to_ratio"])
            c["to_T"], c["to_K"] = T0, K_new
        D, _ = self._muscle_D()
        return dF, D

    def _commit(self, t, Xbar, Ubar, W, F):
        """The step's end (lampreyib.implicit): the muscles advance with the final length and
        rate (linear in the step's change, as the force applied is), and the work is integrated
        with the tension applied at the final rate."""
        c = self._lin
        self._Lm, Vm_f, dL, V_rel_f = self._final_inputs(Xbar - c["X"], W)
        self._Vm[:] = Vm_f
        self._u = c["u"]
        Pc = self.bank.step(self._Lm, self._Vm, self._u, self.dt)
        T_lin = c["Tm"] + c["TL"] * dL + c["TV"] * (self._Vm - c["Vm"])
        if self.Fmax > 0 and T_lin.size:
            err = float(np.max(np.abs(c["scale"] * Pc - T_lin))) / self.Fmax
            self.muscle_linearization_error = max(self.muscle_linearization_error, err)
        self.force[:] = T_lin
        np.multiply(V_rel_f, self.L0, out=self.dLdt)
        self._add_work()

    def step(self):
        self.ib.step(self.dt)

    @property
    def t(self):
        return self.ib.t

    @property
    def nstep(self):
        return self.ib.nstep

    # -- state ---------------------------------------------------------------------------
    def state_dict(self):
        d = {"ib__" + k: v for k, v in self.ib.state_dict().items()}
        d["muscle_state"] = self.bank.state.copy()
        for k in _STATE_ARRAYS:
            d[k.lstrip("_")] = getattr(self, k).copy()
        return d

    def load_state(self, d):
        self.ib.load_state({k[4:]: d[k] for k in d if k.startswith("ib__")})
        ms = np.array(d["muscle_state"], dtype=np.float64)
        if ms.shape != self.bank.state.shape:
            raise LampreyError(f"saved muscle state has shape {ms.shape}, this swimmer {self.bank.state.shape}")
        self.bank.state[...] = ms
        missing = [k.lstrip("_") for k in _STATE_ARRAYS if k.lstrip("_") not in d]
        if missing:
            raise LampreyError(f"the saved state lacks {', '.join(missing)} (written by an older lampreyib?); "
                               "start the run again")
        for k in _STATE_ARRAYS:
            getattr(self, k)[...] = d[k.lstrip("_")]

    # -- outputs -------------------------------------------------------------------------
    def _stride(self, hz):
        return max(1, int(round(1.0 / (hz * self.dt))))

    def outputs(self):
        o = self.config.output
        return {
            "nodes": (self._stride(o.nodes_hz), self._sample_nodes),
            "muscle": (self._stride(o.muscle_hz), self._sample_muscle),
            "vorticity": (self._stride(o.vorticity_hz), self._sample_vorticity),
            "energy": (self._stride(o.energy_hz), self._sample_energy),
        }

    def _sample_nodes(self):
        return {"X": self.ib.X.copy(), "U": self.ib.U.copy()}

    def _sample_muscle(self):
        diag = self.bank.diagnostics(self._Lm, self._Vm)
        out = {k: diag[k].astype(np.float32) for k in ("lc", "vc", "lam", "alpha", "Pc", "Caf", "m")}
        out["force"] = self.force.astype(np.float32)
        out["stim"] = self._u.astype(np.int8)
        out["L"] = self._Lm.astype(np.float32)
        return out

    def _sample_vorticity(self):
        return {"w": self.ib.fluid.vorticity().astype(np.float32)}

    def _sample_energy(self):
        s = self.ib.structure
        com = self.body.centre_of_mass(self.ib.X)
        return {"W_pos": self.W_pos.copy(), "W_neg": self.W_neg.copy(), "com": com,
                "W_pos_mrate": np.float64(self.W_pos_mrate.sum()), "W_neg_mrate": np.float64(self.W_neg_mrate.sum()),
                "kinetic": np.float64(self.ib.fluid.kinetic_energy()),
                "elastic": np.float64(s.elastic_energy(self.ib.X)
                                      + (self.spacing.energy(self.ib.X) if self.spacing is not None else 0.0)
                                      + (self.bending.energy(self.ib.X) if self.bending is not None else 0.0)),
                "muscle_power": np.float64(-np.dot(self.force, self.dLdt))}

    # -- static metadata stored with the run -----------------------------------------------
    def metadata(self):
        b = self.body
        return {"grid": self.grid.config(), "dt": self.dt, "dt_limit": self.dt_limit, "Fmax": self.Fmax,
                "n_nodes": int(self.ib.n_nodes), "n_links": int(self.ib.structure.n_links),
                "n_muscles": int(self.muscle_links.size), "length": b.length, "mass": b.mass,
                "area": b.area, "perimeter": b.perimeter, "w_max": b.w_max}

    def static_arrays(self):
        b = self.body
        return {"midline": b.midline, "left": b.left, "right": b.right, "mass_weights": b.mass_weights,
                "s_muscle": self.s_muscle, "side": self.side, "taper": self.taper, "L0": self.L0,
                "muscle_links": self.muscle_links, "X0": self.X0}

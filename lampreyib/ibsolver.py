r"""The coupled immersed-boundary integrator: a fluid (:mod:`lampreyib.fluid`) and a Lagrangian
structure (:mod:`lampreyib.structure`) advanced together (Peskin 2002).

Scheme (one fluid solve per step, formally second order; Peskin 2002 §6 with the
Adams–Bashforth/Crank–Nicolson fluid step of :class:`lampreyib.fluid.FluidSolver` instead of
his midpoint fluid predictor)::

    U^n        = J(X^n) u^n                                   interpolate
    X^{n+½}    = X^n + (Δt/2) U^n                             predictor
    F^{n+½}    = F(X^{n+½}, t^{n+½})                          structure (links, targets, muscles)
    f^{n+½}    = S(X^{n+½}) F^{n+½}  (+ body forces, e.g. a fringe)
    u^{n+1}    = fluid step of u^n with the force density f^{n+½} (AB2 advection, CN viscosity,
                 exact projection)
    X^{n+1}    = X^n + Δt · ½ [J(X^{n+½}) u^n + J(X^{n+½}) u^{n+1}]

J: interpolation, S: spreading (:mod:`lampreyib.ib`, 4-point Peskin kernel by default).

``scheme="implicit"`` replaces F^{n+½} by the force at the step's own midpoint
(X^n + X^{n+1})/2 and mean node velocity, linearised about the predictor and solved together
with the fluid's response (:mod:`lampreyib.implicit`); the fluid step and the node update are
the same as here, with that force.

Stability for stiff links
-------------------------
The structure is massless and its forces explicit, so Δt is limited by the stiffest links
(MODEL.md §7). For the linearised problem, u^{n+1} − u^n = (Δt/ρ) P S(−K X) and
X^{n+1} − X^n = Δt J u (with the midpoint form above the per-mode amplification matrix has
determinant 1 and trace 2 − Δt² λ/ρ), so a mode of J P S K with eigenvalue λ is stable iff

    Δt < Δt_c = 2 sqrt(ρ / λ_max(J P S K)).

:func:`safe_dt` computes λ_max with ARPACK on the operator (no matrices for J, P, S are
formed) and returns ``safety · Δt_c`` (also capped by the advective CFL limit when the flow
speed is given). Viscosity (the CN Helmholtz factor) only lowers λ; it is left out, which is
conservative. The measured limit is reported by ``lampreyib validate stability``.

Blow-up detection
-----------------
Every step checks that the node positions stay finite, that the advective CFL number of the
velocity stays below ``max_cfl`` and (every ``strain_every`` steps) that no link's strain
exceeds ``max_strain``; a failure raises :class:`lampreyib.errors.LampreyError` naming the time,
the quantity and its likely cause.

State
-----
:meth:`IBIntegrator.state_dict` returns a dict of NumPy arrays (fluid velocity, the AB2
history, node positions, time, step count, structure data); :meth:`IBIntegrator.load_state`
restores it so that a continued run is identical bit for bit.
"""
import numpy as np
import scipy.fft as sfft
import scipy.sparse.linalg as spla

from . import ib
from .errors import LampreyError
from .fluid import FluidSolver, Grid, spectral_solve_numpy
from .structure import Structure

__all__ = ["Grid", "FluidSolver", "IBIntegrator", "NodeFilter", "safe_dt", "stiffness_dt_limit", "damped_dt_limit", "BlowUp"]


class BlowUp(LampreyError):
    """The coupled run became unstable; the message names time, quantity and likely cause.
    Attributes: t, step, quantity, value."""

    def __init__(self, msg, t=None, step=None, quantity=None, value=None):
        super().__init__(msg)
        self.t, self.step, self.quantity, self.value = t, step, quantity, value


def _perp(a):
    """(−a_y, a_x) of each row: a × b = perp(a) · b in 2D."""
    return np.column_stack((-a[:, 1], a[:, 0]))


class NodeFilter:
    r"""A linear map M between the nodes and the delta function: the grid receives S(M F) and
    the nodes move with Mᵀ J u, so the power the nodes' forces put into the fluid is still
    F · (node velocity), step by step.

    M = W − p eᵀ / R², built from a sparse (N × N) matrix W whose columns sum to one (for
    example :func:`lampreyib.body.filament_filter`) and, at the positions X where it acts,
    p = perp(X − X̄) (X̄ the mean node position), R² = Σ |X_j − X̄|², e = perp(Wᵀ X − X). The
    rank-one term undoes what W alone does to the torque: with it,

    * Σ (M F) = Σ F and Σ X × (M F) = Σ X × F exactly (the fluid receives the nodes' net force
      and torque, so a free swimmer stays free);
    * a uniform flow and a rigid rotation of the fluid move every node with them exactly
      (Mᵀ J u = J u for both, since J reproduces them).

    W's rows need not sum to one (near a filament's end they do not).

    ``keep_torque=False`` leaves the rank-one term out (M = W): the fluid then receives the torque
    Σ (Wᵀ X) × F instead of the nodes' own (for the comparison in dev/swimming/filament_ends.py;
    a free swimmer needs the default)."""

    def __init__(self, W, keep_torque=True):
        self.W = W.tocsr()
        self.WT = W.T.tocsr()
        cols = np.asarray(self.W.sum(axis=0)).ravel()
        if cols.size and np.abs(cols - 1.0).max() > 1e-10:
            raise LampreyError(f"a node filter's columns must sum to one (the net force is kept); they are off "
                               f"by up to {np.abs(cols - 1.0).max():.3g}")
        self.keep_torque = bool(keep_torque)
        self._key = None

    def _terms(self, X):
        if self._key is None or self._key[0] is not X or not np.array_equal(self._key[1], X):
            r = X - X.mean(axis=0)
            p = _perp(r)
            e = _perp(self.WT @ X - X) if self.keep_torque else np.zeros_like(X)
            self._key = (X, X.copy(), p, e, float(np.sum(r * r)))
        return self._key[2:]

    def forces(self, F, X):
        """M F at node positions X."""
        p, e, R2 = self._terms(X)
        return np.ascontiguousarray(self.W @ F - p * (float(np.sum(e * F)) / R2))

    def velocities(self, U, X):
        """Mᵀ U at node positions X (U: the interpolated J u)."""
        p, e, R2 = self._terms(X)
        return np.ascontiguousarray(self.WT @ U - e * (float(np.sum(p * U)) / R2))

    def positions(self, X):
        """Where the delta function sees the nodes: at the nodes themselves."""
        return X


class WidthCoupling:
    r"""The fluid sees the body at a fraction c of its width: each side node k, paired with the
    spine node m(k) of its cross-section, is spread and interpolated at
    X̃_k = X_m + c (X_k − X_m), the spine nodes at their own positions. This is a fixed linear map
    X̃ = A X, and the forces and velocities are its exact adjoint pair: the grid receives
    F̃ = A⁻ᵀ F (F̃_k = F_k / c on the side node, −(1/c − 1) F_k added on its spine node) and the
    nodes move with U = A⁻¹ Ũ (U_k = Ũ_m + (Ũ_k − Ũ_m) / c), Ũ the velocity interpolated at X̃.
    Hence, exactly:

    * Σ F̃ = Σ F and Σ X̃ × F̃ = Σ X × F (the fluid receives the nodes' net force and torque, so a
      free swimmer stays free) and each cross-section's force moment about its spine node;
    * Σ F̃ · Ũ = Σ F · U (the power into the fluid is the nodes' own);
    * a uniform flow and a rigid rotation of the fluid move every node with them.

    c = 1 is the body as it is (A = I). The structure's mechanics (links, muscles) do not change:
    only what the fluid sees of the width. ``side``, ``spine``: the side nodes' indices and those
    of their spine nodes (:func:`lampreyib.body.cross_section_pairs`); ``c``: the fraction, in
    (0, 1]."""

    def __init__(self, side, spine, c):
        c = float(c)
        if not (0.0 < c <= 1.0):
            raise LampreyError(f"the coupling width fraction must be in (0, 1], got {c!r}")
        self.side = np.asarray(side, dtype=np.int64)
        self.spine = np.asarray(spine, dtype=np.int64)
        if self.side.shape != self.spine.shape or self.side.ndim != 1:
            raise LampreyError("side and spine must be equal-length 1-D index arrays")
        if np.intersect1d(self.side, self.spine).size or np.unique(self.side).size != self.side.size:
            raise LampreyError("each side node must appear once, and no side node may be a spine node")
        self.c = c

    def positions(self, X):
        """X̃ = A X."""
        if self.c == 1.0:
            return X
        P = np.array(X, dtype=np.float64, copy=True)
        P[self.side] = X[self.spine] + self.c * (X[self.side] - X[self.spine])
        return P

    def forces(self, F, X=None):
        """F̃ = A⁻ᵀ F (X unused: the map is fixed)."""
        if self.c == 1.0:
            return F
        G = np.array(F, dtype=np.float64, copy=True)
        G[self.side] = F[self.side] / self.c
        np.add.at(G, self.spine, -(1.0 / self.c - 1.0) * F[self.side])
        return G

    def velocities(self, U, X=None):
        """U = A⁻¹ Ũ (X unused)."""
        if self.c == 1.0:
            return U
        V = np.array(U, dtype=np.float64, copy=True)
        V[self.side] = U[self.spine] + (U[self.side] - U[self.spine]) / self.c
        return V


class SectionCoupling:
    r"""The fluid sees the body as a line, its spine, with a force and a couple on each
    cross-section; the sides move with their section as a rigid body. Each side node k of spine
    node m moves with U_k = Ũ_m + ω_m perp(X_k − X_m), where Ũ is the velocity interpolated at
    the spine nodes and ω_m = (Ũ_b − Ũ_a) · n̂ / |d| the spine's own rotation rate there (a, b its
    neighbours, d = X_b − X_a, n̂ = perp(d)/|d|). Its exact adjoint: the side node's force joins
    its spine node's, and its moment τ = (X_k − X_m) × F_k becomes the couple ±τ n̂/|d| on a and
    b. Exactly, then: the grid receives the nodes' net force and torque, the power into the fluid
    is the nodes' own, and a uniform flow or a rigid rotation carries every node. The sides
    spread nothing; the width of each section is kept (its sides only turn about the spine).
    ``side``, ``spine`` as for :class:`WidthCoupling`; ``n_spine``: the number of spine nodes,
    which are taken to be nodes 0 … n_spine − 1 in order along the body; ``reach``: how many spine
    nodes either side of m the neighbours a and b are (cut at the ends), so that the couple and
    the turn are spread over about a grid cell rather than between next neighbours."""

    def __init__(self, side, spine, n_spine, reach=1):
        self.side = np.asarray(side, dtype=np.int64)
        self.spine = np.asarray(spine, dtype=np.int64)
        n = int(n_spine)
        if self.side.shape != self.spine.shape or self.side.ndim != 1 or n < 2:
            raise LampreyError("side and spine must be equal-length 1-D index arrays, with ≥ 2 spine nodes")
        if self.spine.min() < 0 or self.spine.max() >= n or (self.side < n).any():
            raise LampreyError("spine indices must be spine nodes (0 … n_spine − 1) and side indices must not")
        p = int(reach)
        if p < 1:
            raise LampreyError(f"reach must be at least 1, got {reach!r}")
        self.a = np.clip(self.spine - p, 0, n - 1)   # the neighbours that give each section's turn
        self.b = np.clip(self.spine + p, 0, n - 1)

    def positions(self, X):
        """The sides are seen at their spine nodes (they spread no force there)."""
        P = np.array(X, dtype=np.float64, copy=True)
        P[self.side] = X[self.spine]
        return P

    def _frame(self, X):
        d = X[self.b] - X[self.a]
        ld = np.sqrt((d * d).sum(axis=1))
        n = _perp(d) / ld[:, None]
        r = X[self.side] - X[self.spine]
        return n, ld, r

    def forces(self, F, X):
        n, ld, r = self._frame(X)
        Fs = F[self.side]
        tau = r[:, 0] * Fs[:, 1] - r[:, 1] * Fs[:, 0]
        G = np.array(F, dtype=np.float64, copy=True)
        G[self.side] = 0.0
        np.add.at(G, self.spine, Fs)
        c = (tau / ld)[:, None] * n
        np.add.at(G, self.b, c)
        np.add.at(G, self.a, -c)
        return G

    def velocities(self, U, X):
        n, ld, r = self._frame(X)
        om = ((U[self.b] - U[self.a]) * n).sum(axis=1) / ld
        V = np.array(U, dtype=np.float64, copy=True)
        V[self.side] = U[self.spine] + om[:, None] * _perp(r)
        return V


class IBIntegrator:
    """Advance a fluid and an immersed structure together.

    Parameters
    ----------
    fluid : FluidSolver (its grid, ρ, μ and velocity are used and advanced)
    structure : lampreyib.structure.Structure or None (fluid only)
    X : (N, 2) initial node positions (default: ``structure.X``)
    kind : the regularized delta ('peskin4', 'cosine4', 'peskin3')
    force_fn : optional callable ``force_fn(t, X, V) -> (N, 2)`` replacing
        ``structure.forces(X)`` (e.g. the swimmer adds muscle tensions); V is the predictor
        velocity J(X^n) u^n of the nodes. Its own state must be saved by its owner.
    body_force : optional callable ``body_force(u, v, fu, fv)`` adding an Eulerian force
        density in place (e.g. :func:`lampreyib.fluid.fringe_force`), evaluated with u^n.
    max_cfl : advective CFL number (max|u| + max|v|) Δt / h above which the run stops (1.0).
    max_strain : link strain |L − R|/R above which the run stops (default 1.0, i.e. a link at
        twice its rest length; None: no check). Links of zero rest length are not checked.
    strain_every : check the strain every this many steps.
    backend : None (compiled kernels for spreading, interpolation and link forces) or
        'numpy' (the NumPy references; the fluid's backend is the FluidSolver's own).
    node_filter : optional :class:`NodeFilter` M (or the sparse W to build one) between the
        nodes and the delta function: the grid receives S(M F) and the nodes move with
        Mᵀ J u. The swimmer's ``numerics.filament_smooth_h`` builds W as a Gaussian along each
        filament (:func:`lampreyib.body.filament_filter`). None: M = I.
    scheme : 'explicit' (the scheme of this module's docstring, the reference) or 'implicit'
        (the linearly implicit step of :mod:`lampreyib.implicit`: the structure's forces at the
        step's midpoint and mean velocity, linearised, solved with the fluid by GMRES).
    linearization : (implicit) the object giving the forces and their derivatives
        (:class:`lampreyib.implicit.ImplicitCoupling`); None: the structure's own
        (:class:`lampreyib.implicit.StructureLinearization`; a ``force_fn`` then needs one).
    implicit_options : (implicit) keyword arguments of :class:`lampreyib.implicit.ImplicitCoupling`
        (tol, maxiter, precond, precond_every, precond_iters, max_refine).
    """

    def __init__(self, fluid, structure=None, X=None, kind="peskin4", force_fn=None, body_force=None,
                 max_cfl=1.0, max_strain=1.0, strain_every=10, backend=None, node_filter=None,
                 scheme="explicit", linearization=None, implicit_options=None):
        if not isinstance(fluid, FluidSolver):
            raise LampreyError(f"fluid must be a FluidSolver, got {type(fluid).__name__}")
        self.fluid = fluid
        self.grid = fluid.grid
        self.structure = structure
        self.kind = ib._kind(kind)
        self.force_fn = force_fn
        self.body_force = body_force
        self.max_cfl = float(max_cfl)
        self.max_strain = None if max_strain is None else float(max_strain)
        self.strain_every = max(1, int(strain_every))
        if backend not in (None, "cython", "numpy"):
            raise LampreyError(f"backend must be None, 'cython' or 'numpy', got {backend!r}")
        self.backend = backend
        # M: the nodes' forces reach the grid as M F and the nodes move with Mᵀ J u (NodeFilter)
        if node_filter is not None and not hasattr(node_filter, "positions"):
            node_filter = NodeFilter(node_filter)
        self.node_filter = node_filter
        # compiled kernels called directly on the integrator's own arrays (validated once
        # here and by construction each step) instead of through the checking wrappers
        self._fast = ib._backend(backend) == "cython"
        self._kcode = ib.KINDS[self.kind]
        if structure is None and X is None:
            self.X = np.zeros((0, 2))
        else:
            X = structure.X if X is None else X
            self.X = np.ascontiguousarray(X, dtype=np.float64).copy()
            if self.X.ndim != 2 or self.X.shape[1] != 2:
                raise LampreyError(f"X has shape {self.X.shape}; expected (N, 2)")
            if structure is not None and self.X.shape[0] != structure.n_nodes:
                raise LampreyError(f"X has {self.X.shape[0]} nodes but the structure has {structure.n_nodes}")
        shp = self.grid.shape
        # the delta-function stencils of X^n and X^{n+1/2} (lampreyib._ib.mac_stencil): the one of
        # X^{n+1/2} serves both the spreading and the corrector's interpolation
        n = self.X.shape[0]
        self._st = [(np.empty((4, n), np.int64), np.empty((4, n, 4))) for _ in range(2)]
        self._fu = np.zeros(shp)
        self._fv = np.zeros(shp)
        self._F = np.zeros_like(self.X)
        self.F = np.zeros_like(self.X)  # the last force applied (at X^{n+1/2})
        self.X_half = self.X.copy()
        self.U = np.zeros_like(self.X)  # node velocity over the last step
        from .implicit import SCHEMES, ImplicitCoupling, StructureLinearization

        if scheme not in SCHEMES:
            raise LampreyError(f"unknown coupled scheme {scheme!r}: use one of {', '.join(map(repr, SCHEMES))}")
        self.scheme = scheme
        self.implicit = None
        if scheme == "implicit":
            if linearization is None:
                if force_fn is not None or structure is None:
                    raise LampreyError("the implicit scheme needs a linearization of the forces (a force_fn alone "
                                       "gives no derivatives)")
                linearization = StructureLinearization(structure)
            self.implicit = ImplicitCoupling(self, linearization, **(implicit_options or {}))

    # -- convenience -------------------------------------------------------------------
    @property
    def t(self):
        return self.fluid.t

    @property
    def nstep(self):
        return self.fluid.nstep

    @property
    def n_nodes(self):
        return self.X.shape[0]

    def _fail(self, dt, quantity, value, cause, t=None, step=None):
        t = self.fluid.t if t is None else t
        step = self.fluid.nstep if step is None else step
        msg = (f"blow-up at t = {t:.6g} s (step {step}, dt = {dt:.4g} s): {quantity} — "
               f"likely cause: {cause}")
        raise BlowUp(msg, t=t, step=step, quantity=quantity, value=value)

    def _dt_hint(self):
        return ("dt above the stiff-link stability limit (lampreyib.ibsolver.safe_dt estimates it)"
                if self.n_nodes else "dt too large for the flow speed (reduce dt)")

    def _structure_forces(self, X):
        if self.structure is None:
            return self._F
        if self.backend == "numpy":
            return self.structure.forces_numpy(X)
        if self._fast and type(self.structure).forces is Structure.forces:
            # X is the integrator's X^{n+1/2}: contiguous, finite (checked as it was made)
            return self.structure._forces_into(X, self._F)
        return self.structure.forces(X, out=self._F)

    # -- the step ----------------------------------------------------------------------
    def step(self, dt):
        """Advance fluid and structure by dt (see the module docstring for the scheme)."""
        dt = float(dt)
        if not (dt > 0.0 and np.isfinite(dt)):
            raise LampreyError(f"dt must be positive and finite, got {dt!r}")
        if self.implicit is not None:
            return self.implicit.step(dt)
        fl = self.fluid
        g = self.grid
        h = g.h
        u0, v0 = fl.u, fl.v
        nf = self.node_filter
        have_nodes = self.n_nodes > 0
        t_start, step_start = fl.t, fl.nstep
        ru, rv, umax, vmax = fl.begin_step(dt)
        # umax, vmax describe u^n, the velocity at the start of this step
        cfl = (umax + vmax) * dt / h
        if not (cfl <= self.max_cfl):
            fl._dt_pending = None
            if not np.isfinite(cfl):
                self._fail(dt, "non-finite fluid velocity", np.nan, self._dt_hint(), t=t_start, step=step_start)
            self._fail(dt, f"CFL number {cfl:.3g} above the limit {self.max_cfl:g} (max|u| = {umax:.4g}, "
                       f"max|v| = {vmax:.4g})", cfl,
                       "flow too fast for dt (reduce dt)" if not have_nodes else
                       "dt too large, or an unstable structure (check dt against safe_dt) driving the flow",
                       t=t_start, step=step_start)
        try:
            if have_nodes:
                X_d = self.X if nf is None else nf.positions(self.X)   # where the delta function sees X^n
                if self._fast:
                    U0 = np.empty_like(self.X)
                    Xh = np.empty_like(self.X)
                    idx, w = self._st[0]
                    ib._ib.mac_stencil(X_d, h, self._kcode, g.ny, g.nx, idx, w)
                    ib._ib.interp_mac_stencil(idx, w, u0, v0, U0, self._kcode)
                    if nf is not None:
                        U0 = nf.velocities(U0, self.X)
                    # X^n is finite (checked when it was made), so a non-finite X^{n+1/2} is U0's
                    if not ib._ib.axpy_finite(self.X, U0, 0.5 * dt, Xh):
                        raise LampreyError("the interpolated node velocity is not finite")
                else:
                    U0 = ib.interp_mac(u0, v0, X_d, h, kind=self.kind, backend=self.backend)
                    if nf is not None:
                        U0 = nf.velocities(U0, self.X)
                    Xh = self.X + (0.5 * dt) * U0
                th = fl.t + 0.5 * dt
                if self.force_fn is not None:
                    F = np.ascontiguousarray(self.force_fn(th, Xh, U0), dtype=np.float64)
                else:
                    F = self._structure_forces(Xh)
                # spread F/ρ straight into the right-hand side (force density / ρ)
                Fs = F if nf is None else nf.forces(F, Xh)
                Xh_d = Xh if nf is None else nf.positions(Xh)   # where the delta function sees X^{n+1/2}
                Fs = Fs * (1.0 / fl.rho) if fl.rho != 1.0 else Fs
                if self._fast and Fs.shape == Xh.shape:
                    if not ib._ib.all_finite(Fs):
                        raise LampreyError("the structure forces are not finite")
                    idx, w = self._st[1]
                    ib._ib.mac_stencil(Xh_d, h, self._kcode, g.ny, g.nx, idx, w)
                    ib._ib.spread_mac_stencil(idx, w, Fs, ru, rv, h, self._kcode)
                else:
                    ib.spread_mac(Xh_d, Fs, g.shape, h, out_u=ru, out_v=rv, kind=self.kind, backend=self.backend)
            if self.body_force is not None:
                self._fu.fill(0.0)
                self._fv.fill(0.0)
                self.body_force(u0, v0, self._fu, self._fv)
                ru += self._fu * (1.0 / fl.rho)
                rv += self._fv * (1.0 / fl.rho)
        except BlowUp:
            fl._dt_pending = None
            raise
        except LampreyError as exc:
            fl._dt_pending = None
            self._fail(dt, f"non-finite values ({exc})", np.nan, self._dt_hint())
        finite = fl.end_step()
        if not finite:
            self._fail(dt, "non-finite fluid velocity", np.nan, self._dt_hint())
        if have_nodes:
            if self._fast:
                Uh = np.empty_like(self.X)
                idx, w = self._st[1]   # the stencil of X^{n+1/2}, computed for the spreading
                ib._ib.interp_mac_avg_stencil(idx, w, u0, v0, fl.u, fl.v, Uh, self._kcode)
            else:
                try:
                    Uh = ib.interp_mac_avg(u0, v0, fl.u, fl.v, Xh_d, h, kind=self.kind, backend=self.backend)
                except LampreyError as exc:
                    self._fail(dt, f"non-finite fluid velocity ({exc})", np.nan, self._dt_hint())
            if nf is not None:
                Uh = nf.velocities(Uh, Xh)
            if self._fast:
                Xn = np.empty_like(self.X)
                finite = ib._ib.axpy_finite(self.X, Uh, dt, Xn)
            else:
                Xn = self.X + dt * Uh
                finite = bool(np.isfinite(Xn.sum()))
            if not finite:
                self._fail(dt, "non-finite node positions", np.nan, self._dt_hint())
            self.X = Xn
            self.X_half = Xh
            self.U = Uh
            self.F = F.copy() if F is self._F else F
            if (self.max_strain is not None and self.structure is not None and self.structure.n_links
                    and fl.nstep % self.strain_every == 0):
                msg = self.structure.check_strain(self.X, self.max_strain)
                if msg:
                    self._fail(dt, f"link strain: {msg}", self.max_strain,
                               "dt above the stiff-link stability limit (see safe_dt), or forces too large "
                               "for the links")
        return self

    def run(self, t_end, dt, callback=None, every=1):
        """Step until t ≥ t_end − dt/2 with a constant dt; ``callback(self)`` every `every` steps."""
        while self.fluid.t < t_end - 0.5 * dt:
            self.step(dt)
            if callback is not None and self.fluid.nstep % every == 0:
                callback(self)
        return self

    # -- state -------------------------------------------------------------------------
    def state_dict(self):
        """The full state as a dict of NumPy arrays (copies)."""
        d = {"fluid_" + k: v for k, v in self.fluid.state_dict().items()}
        d["X"] = self.X.copy()
        d["X_half"] = self.X_half.copy()
        d["U"] = self.U.copy()
        d["F"] = np.array(self.F, copy=True)
        if self.structure is not None:
            for k, v in self.structure.state().items():
                d["structure_" + k] = v
        if self.implicit is not None:
            for k, v in self.implicit.state_dict().items():
                d["implicit_" + k] = v
        return d

    def load_state(self, d):
        """Restore :meth:`state_dict` output (any mapping of arrays, e.g. an NpzFile)."""
        self.fluid.load_state({k[6:]: d[k] for k in d.keys() if k.startswith("fluid_")})
        X = np.ascontiguousarray(d["X"], dtype=np.float64).copy()
        if X.shape != self.X.shape:
            raise LampreyError(f"saved state has {X.shape[0]} nodes; this integrator has {self.X.shape[0]}")
        self.X = X
        self.X_half = np.array(d["X_half"], dtype=float)
        self.U = np.array(d["U"], dtype=float)
        self.F = np.array(d["F"], dtype=float)
        if self.structure is not None:
            st = {k[10:]: d[k] for k in d.keys() if k.startswith("structure_")}
            if st:
                from .structure import Structure

                s = Structure.from_state(st)
                for k in ("link_a", "link_b", "link_K", "link_R", "link_kind", "target_node", "target_pos",
                          "target_K", "X"):
                    setattr(self.structure, k, getattr(s, k))
        if self.implicit is not None:
            st = {k[9:]: d[k] for k in d.keys() if k.startswith("implicit_")}
            if not st:
                raise LampreyError("the saved state is of an explicit run; this integrator is implicit")
            self.implicit.load_state(st)

    def save(self, path):
        np.savez(path, **self.state_dict())

    def restore(self, path):
        with np.load(path) as d:
            self.load_state({k: d[k] for k in d.files})

    # -- helpers -----------------------------------------------------------------------
    def node_velocity(self):
        """J(X) u of the current state, (N, 2)."""
        return ib.interp_mac(self.fluid.u, self.fluid.v, self.X, self.grid.h, kind=self.kind)

    def safe_dt(self, safety=0.8, **kw):
        return safe_dt(self.grid, self.structure, self.X, rho=self.fluid.rho, kind=self.kind, safety=safety,
                       umax=float(np.abs(self.fluid.u).max() + np.abs(self.fluid.v).max()), **kw)


# ----------------------------------------------------------------------------------------
# the stiff-link time-step limit
# ----------------------------------------------------------------------------------------


def _jps_operator(grid, X, K, kind, node_filter=None):
    """LinearOperator x ↦ J P S K x on R^{2N} (unknowns ordered as X.ravel()); with a node
    filter M (:class:`NodeFilter`), x ↦ Mᵀ J P S M K x."""
    h = grid.h
    N = X.shape[0]
    shape = grid.shape
    Xd = X if node_filter is None else node_filter.positions(X)   # where the delta function sees the nodes

    def matvec(x):
        x = np.asarray(x).ravel()
        if np.iscomplexobj(x):
            return matvec(x.real) + 1j * matvec(x.imag)
        F = (K @ x).reshape(N, 2)
        if node_filter is not None:
            F = node_filter.forces(F, X)
        fu, fv = ib.spread_mac(Xd, F, shape, h, kind=kind)
        uh = sfft.rfft2(fu, workers=1)
        vh = sfft.rfft2(fv, workers=1)
        uh, vh = spectral_solve_numpy(uh, vh, grid.ax, grid.ay, 1.0, 0.0)
        pu = sfft.irfft2(uh, s=shape, workers=1)
        pv = sfft.irfft2(vh, s=shape, workers=1)
        U = ib.interp_mac(pu, pv, Xd, h, kind=kind)
        return (U if node_filter is None else node_filter.velocities(U, X)).ravel()

    return spla.LinearOperator((2 * N, 2 * N), matvec=matvec, dtype=float)


def stiffness_dt_limit(grid, structure, X=None, rho=1.0, kind="peskin4", tol=1e-4, link_tension=None,
                       extra_K=None, node_filter=None):
    """Δt_c = 2 sqrt(ρ / λ_max(J P S K)) [s], the explicit-coupling stability limit of the
    structure at positions X (default ``structure.X``); returns (dt_c, λ_max). ``extra_K``: an
    optional (2N × 2N) sparse stiffness of forces the structure does not hold itself (for
    example :meth:`lampreyib.body.SpineBending.stiffness_matrix`), added to its own;
    ``node_filter``: the integrator's :class:`NodeFilter` (or its W), if any."""
    X = structure.X if X is None else np.ascontiguousarray(X, dtype=np.float64)
    K = structure.stiffness_matrix(X, link_tension=link_tension)
    if extra_K is not None:
        K = (K + extra_K).tocsr()
    if K.nnz == 0 or not np.any(K.data):
        return np.inf, 0.0
    if node_filter is not None and not hasattr(node_filter, "positions"):
        node_filter = NodeFilter(node_filter)
    op = _jps_operator(grid, X, K, kind, node_filter)
    n = op.shape[0]
    if n <= 4:
        M = np.column_stack([op.matvec(e) for e in np.eye(n)])
        lam = float(np.max(np.abs(np.linalg.eigvals(M))))
    else:
        v0 = np.random.default_rng(1).standard_normal(n)
        vals = spla.eigs(op, k=1, which="LM", tol=tol, v0=v0, maxiter=5000, return_eigenvectors=False)
        lam = float(np.abs(vals[0]))
    if lam <= 0.0:
        return np.inf, 0.0
    return 2.0 * np.sqrt(rho / lam), lam


def damped_dt_limit(dt_c, beta):
    """The stability limit of the scheme when every link also carries the explicit damping
    tension β·K·dℓ/dt, with dℓ/dt taken from the predictor's node velocity J(X^n) u^n (as the
    swimmer's ``numerics.link_damping_s`` does); dt_c: the limit without it
    (:func:`stiffness_dt_limit`).

    Per mode of J P S K with eigenvalue λ, a = Δt λ/ρ, the step maps (x, u) by
    [[1 − aΔt/2, Δt(1 − aΔt/4 − aβ/2)], [−a, 1 − aΔt/2 − aβ]], of determinant 1 − aβ and trace
    2 − aΔt − aβ; it is stable iff aβ < 2 and a(Δt + 2β) < 4, i.e. Δt² + 2βΔt < dt_c² for the
    largest λ:

        Δt < −β + sqrt(β² + dt_c²)   (= dt_c at β = 0; ≈ dt_c²/(2β) once β ≫ dt_c).

    So damping meant to remove stiff modes lowers the limit, and more so on finer grids, where
    dt_c is smaller."""
    beta = float(beta)
    if beta < 0:
        raise LampreyError(f"link damping must be ≥ 0, got {beta!r}")
    if beta == 0.0 or not np.isfinite(dt_c):
        return float(dt_c)
    return float(dt_c * dt_c / (beta + np.sqrt(beta * beta + dt_c * dt_c)))   # −β + √(β² + dt_c²), without cancellation


def safe_dt(grid, structure, X=None, rho=1.0, kind="peskin4", safety=0.8, umax=None, cfl=0.5,
            link_tension=None, link_damping=0.0):
    """A time step that should be stable: ``safety`` × the stiff-link limit
    (:func:`stiffness_dt_limit`, lowered by :func:`damped_dt_limit` when the links carry the
    explicit damping tension ``link_damping`` · K · dℓ/dt, β in s), and at most ``cfl · h / umax``
    when a flow speed umax (max|u| + max|v|) is given. Returns dt [s]."""
    if not (0 < safety <= 1):
        raise LampreyError(f"safety must be in (0, 1], got {safety!r}")
    dt = np.inf
    if structure is not None:
        dtc, _ = stiffness_dt_limit(grid, structure, X, rho=rho, kind=kind, link_tension=link_tension)
        dt = safety * damped_dt_limit(dtc, link_damping)
    if umax is not None and umax > 0:
        dt = min(dt, cfl * grid.h / umax)
    if not np.isfinite(dt):
        raise LampreyError("no time-step limit: no stiff structure and no flow speed given (pass umax)")
    return float(dt)

r"""The linearly implicit coupled step (``numerics.scheme = "implicit"``): the structure's forces
taken at the step's own midpoint and mean velocity, linearised about the predictor, and solved
together with the fluid's response by a preconditioned Krylov method (Newren, Fogelson, Guy &
Kirby 2007; Ceniceros, Fisher & Roma 2009).

The explicit step (:mod:`lampreyib.ibsolver`) evaluates the force at the predictor
X^{n+½} = X^n + (Δt/2) U^n with the predictor velocity U^n = J(X^n) u^n. Here::

    U^n      = J(X^n) u^n,   X^{n+½} = X^n + (Δt/2) U^n                  predictor (as explicit)
    u^{n+1}  = H[r^n + S F / ρ]                                          the fluid step (as explicit)
    Ū        = J(X^{n+½}) (u^n + u^{n+1}) / 2,   X^{n+1} = X^n + Δt Ū     the nodes (as explicit)
    F        = F(X̄, Ū) linearised about (X^{n+½}, U^n), X̄ = X^n + (Δt/2) Ū = (X^n + X^{n+1})/2:
             = F₀ − Q D W,   W = Ū − U^n,   D = (Δt/2) 𝒦 + 𝒞

H: the fluid's solve (Crank–Nicolson viscosity and exact projection, linear in its right-hand
side r), r^n: the explicit right-hand side (AB2 advection, the explicit half of the viscous
term, any body force). F₀ = F(X^{n+½}, U^n), 𝒦 = −∂F/∂X (the links' tangent stiffness
:meth:`lampreyib.structure.Structure.stiffness_matrix`, the spine's bending, the muscles'
∂F/∂L) and 𝒞 = −∂F/∂V (the muscles' force–velocity factor and any link damping, a damper
on the nodes). Q removes the net torque of the linear correction (for a free structure): the
exact force of internal links at any positions is free of net force and torque, but its
linearisation, spread at X^{n+½}, carries a torque of second order (δX × F₀); Q subtracts it
as a rigid rotation field, so the fluid receives no net force and no net torque at every step.

Since u^{n+1} is linear in F, Ū = U_b + 𝕄 F with U_b = J(u^n + H r^n)/2 and 𝕄 F = J H S F/(2ρ)
(one spreading, one fluid solve and one interpolation per product), and the force solves

    (I + Q D 𝕄) F = F₀ − Q D (U_b − U^n).

It is solved for the force, not for W: the residual is then the force's own inconsistency
(with W = Ū − U^n the residual of the velocity equation is amplified by D, up to
(Δt/Δt_c)², in the force; at a relative 1e-6 that fed a slow growth of round-off on L/137).
GMRES (right-preconditioned, so that the residual it reports is the true one) starts from F₀,
the explicit step's force; U_b takes one fluid solve of r^n. The
preconditioner (:class:`GridMobility`) inverts I + D 𝕄 exactly at the positions and D it is
built from: H is translation invariant on the periodic grid, so restricted to the grid values
the nodes' stencils touch (a band along the body: 265 values on the quick grid, 750 on the
paper's) it is a dense matrix read off the response to one impulse per component, and the
Woodbury identity turns the inverse into a dense LU of that size. (A local approximation of
𝕄 in the nodes' own unknowns, their pairs within a few h, was tried first: truncated, it is
indefinite, and with D large on the stiff modes it made GMRES slower than no preconditioner;
𝕄 ≈ c·J S, the projection left out, did not help either.) Right after a rebuild a solve
takes 1–2 iterations; the factorisation is kept for ``precond_every`` steps (or until a step
needs more than ``precond_iters``), over which a solve takes 6–9. The positions and D it was
made from are part of the saved state, so a resumed run rebuilds the same one.

The swimmer's muscles have a force–velocity factor with a kink at vc = 0 and clips; where
the tension applied and the muscle kernel's at the step's final length and rate differ by more
than 1e-3 Fmax, the linearization's ``refine`` linearises them again about the solved step and
the system is solved again from the last solution (a semi-smooth Newton step; at most
``max_refine``).

With the solved W the fluid is advanced exactly as in the explicit step with the force F, and
the nodes move with the interpolated mean of the old and new velocities; so the power the
nodes put into the fluid is F · Ū, step by step, whatever the solver's tolerance. The
solver's tolerance only decides how close F is to the implicit force. For a linear
structure in an inviscid fluid the step is the implicit midpoint rule of the coupled system,
which conserves its energy (no growth at any Δt); the fluid's viscosity damps it.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from . import ib
from .errors import LampreyError
from .fluid import PAGE_OFFSETS, _fluid, placed, spectral_solve_numpy

__all__ = ["FluidResponse", "fgmres", "LinkBlocks", "FactoredSum", "GridMobility", "interp_matrix", "ImplicitCoupling", "StructureLinearization",
           "link_gradient", "SCHEMES"]

#: the coupled schemes of ``numerics.scheme``
SCHEMES = ("explicit", "implicit")


def _openblas_libs():
    """The OpenBLAS libraries loaded by NumPy and SciPy (their own copies), as ctypes handles
    with ``openblas_set_num_threads_local``; empty where there are none."""
    import ctypes

    libs = []
    try:
        with open("/proc/self/maps") as fh:
            paths = sorted({ln.split()[-1] for ln in fh if "openblas" in ln.lower() and ln.rstrip().endswith(".so")
                            or ("openblas" in ln.lower() and ".so" in ln.split()[-1])})
    except OSError:
        return libs
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
            f = lib.openblas_set_num_threads_local
        except (OSError, AttributeError):
            continue
        f.restype = ctypes.c_int
        f.argtypes = [ctypes.c_int]
        libs.append(f)
    return libs


class _OneBLASThread:
    """A context in which the BLAS of NumPy and SciPy run on one thread. The preconditioner's
    dense factorisation and products are small (a few hundred to a few thousand rows); on a
    machine whose cores are busy, OpenBLAS's threads made them tens of times slower (an LU of
    300 rows: 0.4 s instead of 6 ms), and a run of the study is one core's work anyway."""

    _libs = None

    def __enter__(self):
        if _OneBLASThread._libs is None:
            import scipy.linalg  # noqa: F401  (loads SciPy's OpenBLAS)

            _OneBLASThread._libs = _openblas_libs()
        self._old = [f(1) for f in _OneBLASThread._libs]
        return self

    def __exit__(self, *exc):
        for f, n in zip(_OneBLASThread._libs, self._old):
            f(n)
        return False


class FluidResponse:
    """The fluid solve H of :class:`lampreyib.fluid.FluidSolver` applied to any right-hand side,
    on the solver's own spectral factors and FFT plans, without touching its state: the new
    velocity of ``end_step`` is H of the right-hand side it is given (compiled: in
    streamfunction form, the same calls as ``end_step``)."""

    def __init__(self, fluid):
        self.fl = fluid
        shp = fluid.grid.shape
        self.ru = placed(shp, PAGE_OFFSETS["ru"])
        self.rv = placed(shp, PAGE_OFFSETS["rv"])
        self._w = placed(shp, PAGE_OFFSETS["w"])
        self.u = placed(shp, PAGE_OFFSETS["u"])
        self.v = placed(shp, PAGE_OFFSETS["v"])
        self._dt = None

    def _factors(self, dt):
        fl, g = self.fl, self.fl.grid
        if self._dt != dt:
            nk = g.nx // 2 + 1
            S = np.empty((g.ny, nk))
            Q = np.empty((g.ny, nk))
            _fluid.spectral_factors(g.ax, g.ay, 1.0 / dt, 0.5 * fl.nu, S, Q)
            self._P = Q * (fl.fft.scale / (g.h * g.h))
            self._mean = float(S[0, 0]) / (g.nx * g.ny)
            self._dt = dt

    def solve(self, ru, rv, dt):
        """(u, v) = H(ru, rv) for the step dt; arrays of this object, overwritten by the next call."""
        fl = self.fl
        if fl.backend == "cython":
            self._factors(dt)
            su, sv = _fluid.curl_rhs(ru, rv, self._w)
            wh = fl.fft.forward1(self._w)
            _fluid.spectral_scale(wh, self._P)
            psi = fl.fft.inverse1(wh, self._w)
            if psi is not self._w:   # scipy.fft's inverse returns a new array
                self._w[...] = psi
            _fluid.velocity_from_psi(self._w, self.u, self.v, su * self._mean, sv * self._mean)
            return self.u, self.v
        g = fl.grid
        uh, vh = fl.fft.forward(ru, rv)
        uh, vh = spectral_solve_numpy(uh, vh, g.ax, g.ay, 1.0 / dt, 0.5 * fl.nu)
        u, v = fl.fft.inverse(uh, vh)
        self.u[...] = u
        self.v[...] = v
        return self.u, self.v


def fgmres(matvec, b, psolve=None, tol=1e-6, maxiter=50, x0=None, rtol0=0.0, r0=None, coeffs=False):
    """Right-preconditioned (flexible) GMRES without restarts: x ≈ A⁻¹ b with ‖b − A x‖ ≤
    max(tol ‖b‖, rtol0 ‖b − A x0‖), A given by ``matvec``, the preconditioner by ``psolve``
    (≈ A⁻¹; None: none); x0 the first guess (None: 0), r0 its residual if known (else one
    product makes it). With ``coeffs``, also y: x = x0 + Σ_j y_j z_j, z_j the preconditioned
    vectors in the order ``matvec`` was applied to them (after x0, where it was applied to x0).
    Arnoldi by classical Gram–Schmidt, twice. Returns (x, iterations, relative residual,
    converged). Deterministic: the same inputs give the same bits."""
    b = np.asarray(b, dtype=np.float64)
    n = b.size
    bnorm = float(np.linalg.norm(b))
    x = np.zeros(n) if x0 is None else np.array(x0, dtype=np.float64)
    if bnorm == 0.0:
        return (np.zeros(n), 0, 0.0, True) + ((np.zeros(0),) if coeffs else ())
    if r0 is not None:
        r = np.array(r0, dtype=np.float64)
    else:
        r = b - matvec(x) if x0 is not None else b.copy()
    beta = float(np.linalg.norm(r))
    target = max(tol * bnorm, rtol0 * beta)
    if beta <= target:
        return (x, 0, beta / bnorm, True) + ((np.zeros(0),) if coeffs else ())
    m = max(1, int(maxiter))
    V = np.empty((m + 1, n))
    Z = np.empty((m, n))
    H = np.zeros((m + 1, m))
    cs = np.zeros(m)
    sn = np.zeros(m)
    g = np.zeros(m + 1)
    g[0] = beta
    V[0] = r / beta
    res = beta
    k = 0
    for j in range(m):
        z = V[j] if psolve is None else psolve(V[j])
        Z[j] = z
        w = matvec(z)
        Vj = V[: j + 1]
        h = Vj @ w
        w = w - h @ Vj
        h2 = Vj @ w
        w -= h2 @ Vj
        h += h2
        hn = float(np.linalg.norm(w))
        col = np.empty(j + 2)
        col[: j + 1] = h
        col[j + 1] = hn
        for i in range(j):   # the earlier rotations
            a, c = col[i], col[i + 1]
            col[i], col[i + 1] = cs[i] * a + sn[i] * c, -sn[i] * a + cs[i] * c
        d = math.hypot(col[j], col[j + 1])
        if d == 0.0:
            cs[j], sn[j] = 1.0, 0.0
        else:
            cs[j], sn[j] = col[j] / d, col[j + 1] / d
        col[j], col[j + 1] = d, 0.0
        H[: j + 2, j] = col
        g[j + 1] = -sn[j] * g[j]
        g[j] = cs[j] * g[j]
        res = abs(g[j + 1])
        k = j + 1
        if res <= target or hn == 0.0:
            break
        V[j + 1] = w / hn
    y = np.zeros(k)
    R = H[:k, :k]
    for i in range(k - 1, -1, -1):   # back substitution (R upper triangular)
        s = g[i] - R[i, i + 1:k] @ y[i + 1:k]
        y[i] = s / R[i, i] if R[i, i] != 0.0 else 0.0
    x = x + y @ Z[:k]
    return (x, k, res / bnorm, bool(res <= target)) + ((y,) if coeffs else ())


def link_gradient(X, a, b, n_nodes):
    """The (2N × m) sparse matrix G whose column i is the link's force direction on its nodes:
    +n_i at node a_i, −n_i at node b_i (n = (X_b − X_a)/|X_b − X_a|). A tension T_i along
    every link puts the force G T on the nodes, and the links' length rates are −Gᵀ V."""
    d = X[b] - X[a]
    L = np.hypot(d[:, 0], d[:, 1])
    n = np.divide(d, L[:, None], out=np.zeros_like(d), where=(L > 0)[:, None])
    m = a.size
    cols = np.repeat(np.arange(m), 4)
    rows = np.column_stack((2 * a, 2 * a + 1, 2 * b, 2 * b + 1)).ravel()
    vals = np.column_stack((n[:, 0], n[:, 1], -n[:, 0], -n[:, 1])).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(2 * n_nodes, m))


class LinkBlocks:
    r"""A fast assembly, on a fixed sparsity pattern, of (2N × 2N) matrices made of one 2×2 block
    per link, A_i = c∥_i n_i n_iᵀ + c⊥_i (I − n_i n_iᵀ) (n_i the link's direction), entering as
    +A_i on the blocks (a, a) and (b, b) and −A_i on (a, b) and (b, a), plus a multiple of a
    constant sparse matrix ``extra`` (e.g. a spine's bending). The links' tangent stiffness
    (:meth:`lampreyib.structure.Structure.stiffness_matrix`) is of this form with
    c∥ = K_eff and c⊥ = K_eff (1 − R/L) + T/L; a damper or a spring along the link adds to c∥."""

    def __init__(self, a, b, n_nodes, extra=None):
        a = np.asarray(a, dtype=np.int64)
        b = np.asarray(b, dtype=np.int64)
        self.a, self.b, self.n = a, b, int(n_nodes)
        ci = np.arange(2)

        def blocks(p, q):
            r = (2 * p[:, None, None] + ci[None, :, None]) + 0 * ci[None, None, :]
            c = (2 * q[:, None, None] + ci[None, None, :]) + 0 * ci[None, :, None]
            return r.ravel(), c.ravel()

        parts = [blocks(a, a), blocks(b, b), blocks(a, b), blocks(b, a)]
        rows = np.concatenate([p[0] for p in parts])
        cols = np.concatenate([p[1] for p in parts])
        self._n_link_entries = rows.size
        ex = None if extra is None else extra.tocoo()
        if ex is not None:
            rows = np.concatenate([rows, ex.row.astype(np.int64)])
            cols = np.concatenate([cols, ex.col.astype(np.int64)])
        M = 2 * self.n
        key = rows * M + cols
        uniq, inv = np.unique(key, return_inverse=True)
        self._inv = inv
        self._nnz = uniq.size
        urow, ucol = uniq // M, uniq % M
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(urow, minlength=M))]).astype(np.int32)
        self.indices = ucol.astype(np.int32)   # sorted by row, then column (uniq is sorted)
        self._extra = None if ex is None else np.bincount(inv[self._n_link_entries:], ex.data, minlength=self._nnz)

    def directions(self, X):
        d = X[self.b] - X[self.a]
        L = np.hypot(d[:, 0], d[:, 1])
        n = np.divide(d, L[:, None], out=np.zeros_like(d), where=(L > 0)[:, None])
        return n, L

    def matrix(self, n, c_par, c_perp, extra_scale=0.0):
        """The matrix for the link directions n (m, 2) and coefficients c∥, c⊥ (m,)."""
        nn = n[:, :, None] * n[:, None, :]
        A = (c_par - c_perp)[:, None, None] * nn
        A[:, 0, 0] += c_perp
        A[:, 1, 1] += c_perp
        A = A.reshape(-1, 4)
        vals = np.concatenate([A.ravel(), A.ravel(), -A.ravel(), -A.ravel()])
        data = np.bincount(self._inv[: self._n_link_entries], vals, minlength=self._nnz)
        if self._extra is not None and extra_scale != 0.0:
            data += extra_scale * self._extra
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(2 * self.n, 2 * self.n))


def _csr_state(prefix, A):
    A = A.tocsr()
    return {prefix + "_data": A.data.copy(), prefix + "_indices": A.indices.astype(np.int64),
            prefix + "_indptr": A.indptr.astype(np.int64), prefix + "_shape": np.array(A.shape, dtype=np.int64)}


def _csr_from_state(prefix, d):
    shape = tuple(int(x) for x in np.asarray(d[prefix + "_shape"]))
    return sp.csr_matrix((np.array(d[prefix + "_data"], dtype=np.float64), np.array(d[prefix + "_indices"]),
                          np.array(d[prefix + "_indptr"])), shape=shape)


class FactoredSum:
    """A (2N × 2N) matrix B + Σ_k G_k C_k G_kᵀ kept in its factors (B, G_k, C_k sparse; G_k
    thin, e.g. the links' directions (:func:`link_gradient`), C_k coupling a few links, such as
    a damper through a smoothing along the body), so that S D J (:class:`GridMobility`) is
    formed from thin products instead of the product's many entries."""

    def __init__(self, base, terms=()):
        self.base = base.tocsr()
        self.terms = [(G.tocsr(), C.tocsr()) for G, C in terms]
        self.shape = self.base.shape

    def __matmul__(self, x):
        y = self.base @ x
        for G, C in self.terms:
            y = y + G @ (C @ (G.T @ x))
        return y

    def sandwich(self, St, h2):
        """St D St.T h2 (= S_t D J_t with J_t = h2 S_tᵀ), a sparse matrix."""
        out = St @ self.base @ (St.T * h2)
        for G, C in self.terms:
            P = (St @ G).tocsr()
            out = out + P @ C @ (P.T * h2)
        return out.tocsr()

    def state(self):
        d = _csr_state("base", self.base)
        d["n_terms"] = np.int64(len(self.terms))
        for k, (G, C) in enumerate(self.terms):
            d.update(_csr_state(f"G{k}", G))
            d.update(_csr_state(f"C{k}", C))
        return d

    @classmethod
    def from_state(cls, d):
        n = int(d["n_terms"])
        return cls(_csr_from_state("base", d), [(_csr_from_state(f"G{k}", d), _csr_from_state(f"C{k}", d))
                                                for k in range(n)])


class StructureLinearization:
    """The linearisation of a plain :class:`lampreyib.structure.Structure` (links and targets):
    F₀ = F(X), 𝒦 = its tangent stiffness, no velocity dependence. ``extra_K``: a constant
    stiffness of forces added by ``extra_force(X, F)`` (e.g. a spine's bending)."""

    def __init__(self, structure, extra_force=None, extra_K=None):
        self.structure = structure
        self.extra_force = extra_force
        self.extra_K = extra_K
        self.free = structure.n_targets == 0

    def linearize(self, t, X, V, dt):
        F = self.structure.forces(X)
        K = self.structure.stiffness_matrix(X)
        if self.extra_force is not None:
            self.extra_force(X, F)
        if self.extra_K is not None:
            K = K + self.extra_K
        D = ((0.5 * dt) * K).tocsr()
        return F, D, D

    def commit(self, t, X, V, W, F):
        pass


def interp_matrix(idx, w, ny, nx):
    """The interpolation J of the MAC stencils ``idx`` (4, N), ``w`` (4, N, 4) of
    :func:`lampreyib._ib.mac_stencil` as a sparse (2N × 2 ny nx) matrix: row 2k + c is node k's
    component c, column c·ny·nx + j·nx + i the grid value of component c at [j, i]. Spreading
    is its transpose divided by h²."""
    N = idx.shape[1]
    G = ny * nx
    a = np.arange(4)
    rows, cols, vals = [], [], []
    for c in range(2):
        ix = (idx[2 * c][:, None, None] + a[None, None, :]) % nx
        iy = (idx[2 * c + 1][:, None, None] + a[None, :, None]) % ny
        wt = w[2 * c][:, None, :] * w[2 * c + 1][:, :, None]
        rows.append(np.broadcast_to((2 * np.arange(N) + c)[:, None, None], wt.shape).ravel())
        cols.append((c * G + iy * nx + ix).ravel())
        vals.append(wt.ravel())
    return (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals))


class GridMobility:
    r"""The preconditioner of the implicit step: I + D 𝕄 inverted exactly at the positions and
    D it is built from. H is translation invariant on the periodic grid, so its restriction
    H_t to the grid values that the nodes' stencils touch (a band along the body) is a dense
    matrix read from the response to one impulse per velocity component (:meth:`kernel`,
    once per Δt). With J_t, S_t = J_tᵀ/h² the interpolation and spreading on those values,
    𝕄 = J_t H_t S_t / (2ρ) exactly (no node filter), and by the Woodbury identity

        (I + D 𝕄)⁻¹ = I − D J_t H̃_t (I + S_t D J_t H̃_t)⁻¹ S_t,   H̃_t = H_t / (2ρ),

    a dense LU of the size of the touched band (a few hundred to a few thousand values)
    rather than of the nodes' 2N unknowns; H̃_t B⁻¹ (B the bracket) is formed once per build."""

    def __init__(self, response, kind):
        self.resp = response
        self.kind = kind
        self._dt = None

    def kernel(self, dt):
        if self._dt != dt:
            r = self.resp
            k = {}
            for c in range(2):
                r.ru.fill(0.0)
                r.rv.fill(0.0)
                (r.ru if c == 0 else r.rv)[0, 0] = 1.0
                u, v = r.solve(r.ru, r.rv, dt)
                k[(0, c)] = u.copy()
                k[(1, c)] = v.copy()
            self._k = k
            self._dt = dt
        return self._k

    def kernel_tiled(self, dt):
        """The kernels of :meth:`kernel` tiled 2 × 2 and flattened ((2 ny) · (2 nx) values each)."""
        if getattr(self, "_tiled_dt", None) != dt:
            self._tiled = {key: np.tile(v, (2, 2)).ravel() for key, v in self.kernel(dt).items()}
            self._tiled_dt = dt
        return self._tiled

    def build(self, Xd, D, dt, kcode, rho):
        """For node positions Xd (where the delta function sees the nodes) and D (sparse or
        :class:`FactoredSum`): the function c with (I + D 𝕄)⁻¹ v = v − c(v) at them."""
        import scipy.linalg as sla

        g = self.resp.fl.grid
        ny, nx, h = g.ny, g.nx, g.h
        G = ny * nx
        N = Xd.shape[0]
        idx = np.empty((4, N), np.int64)
        w = np.empty((4, N, 4))
        ib._ib.mac_stencil(np.ascontiguousarray(Xd), h, kcode, ny, nx, idx, w)
        rows, cols, vals = interp_matrix(idx, w, ny, nx)
        touched, col_t = np.unique(cols, return_inverse=True)
        nt = touched.size
        Jt = sp.csr_matrix((vals, (rows, col_t)), shape=(2 * N, nt))
        St = (Jt.T * (1.0 / (h * h))).tocsr()
        k = self.kernel_tiled(dt)
        comp = touched // G
        p = touched % G
        jy, ix = p // nx, p % nx
        Ht = np.empty((nt, nt))
        # H_t[(c, j, i), (c2, j2, i2)] = kernel_{c c2}[(j − j2) mod ny, (i − i2) mod nx], read from
        # the kernel tiled 2 × 2 (no modulo): flat index (j − j2 + ny)·2nx + (i − i2 + nx)
        for c in range(2):
            m1 = np.flatnonzero(comp == c)
            a1 = jy[m1] * (2 * nx) + ix[m1] + (ny * 2 * nx + nx)
            for c2 in range(2):
                m2 = np.flatnonzero(comp == c2)
                a2 = jy[m2] * (2 * nx) + ix[m2]
                Ht[np.ix_(m1, m2)] = np.take(k[(c, c2)], a1[:, None] - a2[None, :])
        Ht *= 0.5 / rho
        if not isinstance(D, FactoredSum):
            D = FactoredSum(D)
        SDJ = D.sandwich(St, h * h)
        B = SDJ.toarray() @ Ht
        B[np.diag_indices(nt)] += 1.0
        lu = sla.lu_factor(B, check_finite=False, overwrite_a=True)
        # H̃_t B⁻¹ formed once (from Bᵀ Z = H̃_tᵀ), so that each application is one dense product
        HB = np.ascontiguousarray(sla.lu_solve(lu, Ht.T, trans=1, check_finite=False).T)

        def correction(v):
            # (I + D 𝕄)⁻¹ v = v − D J_t H̃_t B⁻¹ S_t v (the push-through identity on the above)
            return D @ (Jt @ (HB @ (St @ v)))

        self.n_touched = nt
        return correction


def _perp_flat(X):
    r = X - X.mean(axis=0)
    return np.column_stack((-r[:, 1], r[:, 0])).ravel()


class ImplicitCoupling:
    """The implicit step of an :class:`lampreyib.ibsolver.IBIntegrator` (module docstring).

    linearization : an object with ``linearize(t, X, V, dt) -> (F₀, D, D_pc)`` (F₀ (N, 2);
        D = (Δt/2) 𝒦 + 𝒞 with 𝒦 = −∂F/∂X and 𝒞 = −∂F/∂V, (2N × 2N), anything that multiplies a
        vector with ``@``, or None for none; D_pc a sparse matrix or :class:`FactoredSum` equal or
        close to D, for the preconditioner, or a function returning one (called only where the
        preconditioner is rebuilt), or None for D itself) evaluated without advancing any
        state of its own, ``commit(t, X̄, Ū, W, F)`` called once the step is done (X̄ the mean
        of the old and new positions, Ū the nodes' mean velocity, W = Ū − U^n, F the force
        applied), where it advances its state, and ``free`` (whether the structure is free, so
        that its net torque is kept zero).
    tol, maxiter : GMRES's relative tolerance and most iterations per solve.
    max_refine : where the linearization has ``refine(W) -> None or (ΔF₀, D)`` (the forces
        linearised again about the solved step; the swimmer's muscles, whose force–velocity
        factor has a kink and clips), at most this many further solves per step, each from the
        last solution.
    precond : 'grid' (:class:`GridMobility`, exact where it is built), or 'none'.
    precond_every : steps between rebuilds of the preconditioner; it is also rebuilt after a
        step whose solve needed more than ``precond_iters`` iterations. A rebuild costs a dense
        LU of the touched grid values (on the paper's grid about as much as 20–30 iterations);
        right after one a solve takes 1–2 iterations, a few steps later 6–9 (the nodes have
        moved by a few hundredths of a cell, and D changed with them), growing slowly.
    """

    def __init__(self, integrator, linearization, tol=1e-6, maxiter=60, precond="grid", precond_every=25,
                 precond_iters=16, max_refine=3):
        if precond not in ("grid", "none"):
            raise LampreyError(f"precond must be 'grid' or 'none', got {precond!r}")
        if not (tol > 0 and tol < 1):
            raise LampreyError(f"the Krylov tolerance must be in (0, 1), got {tol!r}")
        self.it = integrator
        self.lin = linearization
        self.tol = float(tol)
        self.maxiter = int(maxiter)
        self.precond = precond
        self.precond_every = max(1, int(precond_every))
        self.precond_iters = max(1, int(precond_iters))
        self.resp = FluidResponse(integrator.fluid)
        self._gm = GridMobility(self.resp, integrator.kind)
        self._pc = None
        # the preconditioner's inputs (saved with the state so that a resumed run rebuilds it)
        self.pc_X = None
        self.pc_D = None
        self.pc_dt = 0.0
        self.pc_step = -1
        self.pc_iters = 0
        self.last_iters = 0
        self.last_residual = 0.0
        self.iterations = 0       # cumulative Krylov iterations
        self.solves = 0           # steps solved
        self.pc_builds = 0
        self.refinements = 0      # cumulative re-linearisations (linearization.refine)
        self.max_refine = int(max_refine)

    # -- products ------------------------------------------------------------------------
    def _spread(self, F, out_u, out_v):
        it = self.it
        g = it.grid
        if it._fast:
            idx, w = it._st[1]
            ib._ib.spread_mac_stencil(idx, w, F, out_u, out_v, g.h, it._kcode)
        else:
            ib.spread_mac(self._Xh_d, F, g.shape, g.h, out_u=out_u, out_v=out_v, kind=it.kind, backend=it.backend)

    def _interp_avg(self, u0, v0, u1, v1):
        it = self.it
        if it._fast:
            U = np.empty_like(it.X)
            idx, w = it._st[1]
            ib._ib.interp_mac_avg_stencil(idx, w, u0, v0, u1, v1, U, it._kcode)
            return U
        return ib.interp_mac_avg(u0, v0, u1, v1, self._Xh_d, it.grid.h, kind=it.kind, backend=it.backend)

    def _interp(self, u, v):
        it = self.it
        if it._fast:
            U = np.empty_like(it.X)
            idx, w = it._st[1]
            ib._ib.interp_mac_stencil(idx, w, u, v, U, it._kcode)
            return U
        return ib.interp_mac(u, v, self._Xh_d, it.grid.h, kind=it.kind, backend=it.backend)

    def _mobility(self, F, dt):
        """𝕄 F = J H S F / (2ρ) at X^{n+½}, through the node filter if any."""
        it, r = self.it, self.resp
        nf = it.node_filter
        Fs = F if nf is None else nf.forces(F, self._Xh)
        Fs = np.ascontiguousarray(Fs * (0.5 / it.fluid.rho))
        r.ru.fill(0.0)
        r.rv.fill(0.0)
        self._spread(Fs, r.ru, r.rv)
        u, v = r.solve(r.ru, r.rv, dt)
        U = self._interp(u, v)
        return U if nf is None else nf.velocities(U, self._Xh)

    # -- the preconditioner --------------------------------------------------------------
    def _build_pc(self, X, D, dt):
        it = self.it
        nf = it.node_filter
        Xd = X if nf is None else nf.positions(X)
        self._pc = self._gm.build(Xd, D, dt, it._kcode, it.fluid.rho)
        self.pc_builds += 1

    def _ensure_pc(self, X, D, dt):
        if self.precond == "none" or D is None:
            return None
        fl = self.it.fluid
        stale = (self._pc is None or self.pc_dt != dt or fl.nstep - self.pc_step >= self.precond_every
                 or self.last_iters > self.precond_iters)
        if stale:
            if callable(D) and not hasattr(D, "shape"):
                D = D()
            self.pc_X = np.array(X, copy=True)
            self.pc_D = D if isinstance(D, FactoredSum) else FactoredSum(D.tocsr(copy=True))
            self.pc_dt = dt
            self.pc_step = fl.nstep
            self._build_pc(self.pc_X, self.pc_D, dt)
            self._fresh = True
        return self._pc

    # -- the step ------------------------------------------------------------------------
    def step(self, dt):
        """One implicit coupled step of the integrator (module docstring)."""
        with _OneBLASThread():
            return self._step(dt)

    def _step(self, dt):
        from .ibsolver import BlowUp

        it = self.it
        fl = it.fluid
        g = it.grid
        h = g.h
        nf = it.node_filter
        u0, v0 = fl.u, fl.v
        have_nodes = it.n_nodes > 0
        t_start, step_start = fl.t, fl.nstep
        ru, rv, umax, vmax = fl.begin_step(dt)
        cfl = (umax + vmax) * dt / h
        if not (cfl <= it.max_cfl):
            fl._dt_pending = None
            if not np.isfinite(cfl):
                it._fail(dt, "non-finite fluid velocity", np.nan, it._dt_hint(), t=t_start, step=step_start)
            it._fail(dt, f"CFL number {cfl:.3g} above the limit {it.max_cfl:g} (max|u| = {umax:.4g}, "
                     f"max|v| = {vmax:.4g})", cfl, "flow too fast for dt (reduce dt)", t=t_start, step=step_start)
        try:
            if it.body_force is not None:
                it._fu.fill(0.0)
                it._fv.fill(0.0)
                it.body_force(u0, v0, it._fu, it._fv)
                ru += it._fu * (1.0 / fl.rho)
                rv += it._fv * (1.0 / fl.rho)
            if have_nodes:
                X = it.X
                X_d = X if nf is None else nf.positions(X)
                if it._fast:
                    Up = np.empty_like(X)
                    idx, w = it._st[0]
                    ib._ib.mac_stencil(X_d, h, it._kcode, g.ny, g.nx, idx, w)
                    ib._ib.interp_mac_stencil(idx, w, u0, v0, Up, it._kcode)
                else:
                    Up = ib.interp_mac(u0, v0, X_d, h, kind=it.kind, backend=it.backend)
                if nf is not None:
                    Up = nf.velocities(Up, X)
                Xh = X + (0.5 * dt) * Up
                if not np.isfinite(Xh.sum()):
                    raise LampreyError("the interpolated node velocity is not finite")
                self._Xh = Xh
                self._Xh_d = Xh if nf is None else nf.positions(Xh)
                if it._fast:
                    idx, w = it._st[1]
                    ib._ib.mac_stencil(self._Xh_d, h, it._kcode, g.ny, g.nx, idx, w)
                th = fl.t + 0.5 * dt
                F0, D, D_pc = self.lin.linearize(th, Xh, Up, dt)
                F0 = np.ascontiguousarray(F0, dtype=np.float64)
                if not np.isfinite(F0.sum()):
                    raise LampreyError("the structure forces are not finite")
                p = _perp_flat(Xh) if getattr(self.lin, "free", False) else None
                pp = float(p @ p) if p is not None else 0.0

                def Q(y):
                    if p is not None and pp > 0:
                        y = y - p * (float(p @ y) / pp)
                    return y

                # U_b = J(u^n + H r^n)/2 from one solve of r^n
                r = self.resp
                ua, va = r.solve(ru, rv, dt)
                Ub = self._interp_avg(u0, v0, ua, va)
                if nf is not None:
                    Ub = nf.velocities(Ub, Xh)
                dU = (Ub - Up).ravel()
                F0f = F0.ravel()
                k, res, ok = 0, 0.0, True
                if D is None:
                    F = F0f
                else:
                    self._fresh = False
                    pc = self._ensure_pc(Xh, D if D_pc is None else D_pc, dt)
                    psolve = None if pc is None else (lambda v: v - Q(pc(v)))   # ≈ (I + Q D 𝕄)⁻¹
                    images = []   # 𝕄 of every vector the operator is applied to, in order

                    def matvec(x):
                        Mx = self._mobility(x.reshape(-1, 2), dt).ravel()
                        images.append(Mx)
                        return x + Q(D @ Mx)

                    # (I + Q D 𝕄) F = F₀ − Q D (U_b − U^n), from F₀ (the explicit force)
                    rhs = F0f - Q(D @ dU)
                    F, k, res, ok, y = fgmres(matvec, rhs, psolve, self.tol, self.maxiter, x0=F0f, coeffs=True)
                    MF = images[0] + (y @ np.asarray(images[1:1 + y.size]) if y.size else 0.0)
                    if self._fresh:
                        self.pc_iters = k
                    refine = getattr(self.lin, "refine", None)
                    n_ref = 0
                    while ok and refine is not None and n_ref < self.max_refine:
                        upd = refine((dU + MF).reshape(-1, 2))   # W = U_b + 𝕄 F − U^n
                        if upd is None:
                            break
                        dF0, D = upd   # the forces linearised again about the solved step (semi-smooth Newton)
                        F0f = F0f + dF0.ravel()
                        rhs = F0f - Q(D @ dU)
                        r0 = rhs - F - Q(D @ MF)
                        images = [MF]
                        # the correction to 1e-2 of its own size (or to tol, if that is looser)
                        F, k2, res, ok, y = fgmres(matvec, rhs, psolve, self.tol, self.maxiter, x0=F, rtol0=1e-2,
                                                   r0=r0, coeffs=True)
                        MF = images[0] + (y @ np.asarray(images[1:1 + y.size]) if y.size else 0.0)
                        k += k2
                        n_ref += 1
                    self.refinements += n_ref
                self.last_iters, self.last_residual = k, res
                self.iterations += k
                self.solves += 1
                if not ok:
                    fl._dt_pending = None
                    raise BlowUp(
                        f"implicit step at t = {fl.t:.6g} s (step {fl.nstep}, dt = {dt:.4g} s): GMRES did not converge "
                        f"in {k} iterations (relative residual {res:.3g} > tol {self.tol:g}) — likely cause: dt too "
                        f"large for the linearised forces, or a structure driven unstable (raise krylov_maxiter or "
                        f"reduce dt)", t=fl.t, step=fl.nstep, quantity="implicit solve", value=res)
                F = F.reshape(-1, 2)
                F = np.ascontiguousarray(F)
                Fs = F if nf is None else nf.forces(F, Xh)
                Fs = np.ascontiguousarray(Fs * (1.0 / fl.rho))
                if not np.isfinite(Fs.sum()):
                    raise LampreyError("the implicit forces are not finite")
                self._spread(Fs, ru, rv)
        except BlowUp:
            fl._dt_pending = None
            raise
        except LampreyError as exc:
            fl._dt_pending = None
            it._fail(dt, f"non-finite values ({exc})", np.nan, it._dt_hint())
        finite = fl.end_step()
        if not finite:
            it._fail(dt, "non-finite fluid velocity", np.nan, it._dt_hint())
        if have_nodes:
            Ubar = self._interp_avg(u0, v0, fl.u, fl.v)
            if nf is not None:
                Ubar = nf.velocities(Ubar, Xh)
            Xn = X + dt * Ubar
            if not np.isfinite(Xn.sum()):
                it._fail(dt, "non-finite node positions", np.nan, it._dt_hint())
            Xbar = X + (0.5 * dt) * Ubar
            self.lin.commit(th, Xbar, Ubar, Ubar - Up, F)
            it.X = Xn
            it.X_half = Xh
            it.U = Ubar
            it.F = F
            if (it.max_strain is not None and it.structure is not None and it.structure.n_links
                    and fl.nstep % it.strain_every == 0):
                msg = it.structure.check_strain(it.X, it.max_strain)
                if msg:
                    it._fail(dt, f"link strain: {msg}", it.max_strain,
                             "dt too large for the linearised forces, or forces too large for the links")
        return it

    # -- state ---------------------------------------------------------------------------
    def state_dict(self):
        d = {"pc_step": np.int64(self.pc_step), "pc_dt": np.float64(self.pc_dt), "pc_iters": np.int64(self.pc_iters),
             "last_iters": np.int64(self.last_iters)}
        if self.pc_X is not None:
            d["pc_X"] = self.pc_X.copy()
            for k, v in self.pc_D.state().items():
                d["pc_D_" + k] = v
        return d

    def load_state(self, d):
        self.pc_step = int(d["pc_step"])
        self.pc_dt = float(d["pc_dt"])
        self.pc_iters = int(d["pc_iters"])
        self.last_iters = int(d["last_iters"])
        self._pc = None
        if "pc_X" in d:
            self.pc_X = np.array(d["pc_X"], dtype=np.float64)
            self.pc_D = FactoredSum.from_state({k[5:]: d[k] for k in d if k.startswith("pc_D_")})
            if self.precond != "none":
                with _OneBLASThread():
                    self._build_pc(self.pc_X, self.pc_D, self.pc_dt)
        else:
            self.pc_X = self.pc_D = None

r"""A small Lagrangian kit for immersed-boundary structures: nodes, spring links, target points.

Units (2D, everything per unit depth): positions in cm, forces in dyn/cm, link and target
stiffness in dyn/cm² (force per unit depth per unit extension), energies in erg/cm. Any
consistent unit system works: nothing here depends on it.

Nodes
    N points with positions X (N, 2) [cm].
Links (paper §2.2: midline, lateral "collagen", cross and diagonal links)
    link m joins nodes a = ia[m] and b = ib[m]; with d = X_b − X_a, L = |d|, n = d / L, the
    force on node a is

        F_a = (K (L − R) + T) n        kind 0, linear spring
        F_a = (K (L − R)⁺ + T) n       kind 1, tension-only spring ((·)⁺ = max(·, 0))

    and F_b = −F_a. R is the rest length [cm]; T [dyn/cm] is an optional extra tension (the
    muscle hook, ``link_tension``), pulling the two nodes together when T > 0. All link forces
    are central and come in equal and opposite pairs, so their total force and total torque
    are zero (a free swimmer). A link of zero length exerts no force.
Target points (tethers, prescribed motion)
    target t pulls node p = node[t] towards the position P_t with F_p = K_t (P_t − X_p);
    the positions P_t may be updated every step (``set_target_positions``).

Elastic energy [erg/cm]  E = Σ_links ½ K (L − R)²  (⁺ for tension-only) + Σ_targets ½ K_t |P_t − X_p|²,
with F = −∂E/∂X for the spring and target parts (T is an active force, not in E).

The default backend for forces, lengths and rates is the compiled module
:mod:`lampreyib._links`; the ``*_numpy`` methods are NumPy references.
"""
import math

import numpy as np
import scipy.sparse as sp

from .errors import LampreyError

try:
    from . import _links
except ImportError:  # pragma: no cover - exercised only in an unbuilt checkout
    _links = None

LINEAR = 0
"""Link kind: linear spring (resists extension and compression)."""
TENSION_ONLY = 1
"""Link kind: tension-only spring (resists extension only), e.g. the lateral collagen."""

BACKEND = "cython" if _links is not None else "numpy"

_STATE_KEYS = (
    "X",
    "link_a",
    "link_b",
    "link_K",
    "link_R",
    "link_kind",
    "target_node",
    "target_pos",
    "target_K",
)


def _as_positions(X, n, name="X"):
    """X as a C-contiguous float64 (n, 2) array with finite entries, else LampreyError."""
    try:
        X = np.ascontiguousarray(X, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise LampreyError(f"{name} cannot be read as a float64 array: {exc}") from None
    if X.ndim != 2 or X.shape[1] != 2 or (n is not None and X.shape[0] != n):
        want = "(N, 2)" if n is None else f"({n}, 2)"
        raise LampreyError(f"{name} has shape {X.shape}; expected {want}")
    if not np.isfinite(X.sum()):
        msg = nonfinite_message(X, name)
        if msg:
            raise LampreyError(msg)
    return X


def nonfinite_message(X, name="X"):
    """None if every entry of X (N, 2) is finite, else a message naming the first bad node."""
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1)) if X.ndim == 2 else np.flatnonzero(~np.isfinite(X))
    if len(bad) == 0:
        return None
    k = int(bad[0])
    more = f" ({len(bad)} nodes in all)" if len(bad) > 1 else ""
    return f"{name}: node {k} has a non-finite position {X[k].tolist()}{more}"


def _per_item(v, m, name, *, nonneg=True):
    """Broadcast a scalar or (m,) value to a float64 (m,) array, finite (and ≥ 0)."""
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise LampreyError(f"{name} cannot be read as numbers: {exc}") from None
    if a.ndim == 0:
        a = np.full(m, float(a))
    if a.shape != (m,):
        raise LampreyError(f"{name} has shape {a.shape}; expected a scalar or ({m},)")
    if not np.all(np.isfinite(a)):
        raise LampreyError(f"{name}[{int(np.flatnonzero(~np.isfinite(a))[0])}] is not finite")
    if nonneg and np.any(a < 0):
        k = int(np.flatnonzero(a < 0)[0])
        raise LampreyError(f"{name}[{k}] = {a[k]} is negative; expected ≥ 0")
    return np.ascontiguousarray(a)


class Structure:
    """Nodes, spring links and target points of an immersed elastic structure.

    Parameters
    ----------
    X : (N, 2) node positions [cm]: the reference configuration, used for default rest
        lengths and default target positions. Kept as ``self.X`` (a copy).

    Attributes (plain arrays; see :meth:`state`)
    ----------
    X : (N, 2) float64                 reference node positions
    link_a, link_b : (M,) intp         end nodes of each link
    link_K : (M,) float64              stiffness [dyn/cm²]
    link_R : (M,) float64              rest length [cm]
    link_kind : (M,) int32             LINEAR (0) or TENSION_ONLY (1)
    target_node : (P,) intp            node of each target point
    target_pos : (P, 2) float64        target positions [cm]
    target_K : (P,) float64            target stiffness [dyn/cm²]
    """

    def __init__(self, X):
        self.X = _as_positions(X, None).copy()
        if self.X.shape[0] == 0:
            raise LampreyError("a Structure needs at least one node; X has shape (0, 2)")
        self.link_a = np.zeros(0, dtype=np.intp)
        self.link_b = np.zeros(0, dtype=np.intp)
        self.link_K = np.zeros(0)
        self.link_R = np.zeros(0)
        self.link_kind = np.zeros(0, dtype=np.int32)
        self.target_node = np.zeros(0, dtype=np.intp)
        self.target_pos = np.zeros((0, 2))
        self.target_K = np.zeros(0)

    # -- sizes ---------------------------------------------------------------------------
    @property
    def n_nodes(self):
        return self.X.shape[0]

    @property
    def n_links(self):
        return self.link_a.shape[0]

    @property
    def n_targets(self):
        return self.target_node.shape[0]

    def __repr__(self):
        return f"Structure({self.n_nodes} nodes, {self.n_links} links, {self.n_targets} targets)"

    # -- builders ------------------------------------------------------------------------
    def _node_indices(self, idx, name):
        try:
            a = np.asarray(idx)
        except (TypeError, ValueError):
            raise LampreyError(f"{name} cannot be read as node indices") from None
        if a.ndim == 0:
            a = a.reshape(1)
        if a.ndim != 1:
            raise LampreyError(f"{name} has shape {a.shape}; expected a 1-D array of node indices")
        if a.dtype == bool:
            raise LampreyError(f"{name} is a boolean array; expected node indices (use np.flatnonzero)")
        if a.size and not np.issubdtype(a.dtype, np.integer):
            if not np.all(np.equal(np.mod(a, 1), 0)):
                raise LampreyError(f"{name} contains non-integer node indices")
        a = a.astype(np.intp)
        if a.size and (a.min() < 0 or a.max() >= self.n_nodes):
            k = int(np.flatnonzero((a < 0) | (a >= self.n_nodes))[0])
            raise LampreyError(f"{name}[{k}] = {a[k]} is not a node index (0..{self.n_nodes - 1})")
        return a

    def add_links(self, ia, ib, K, R=None, tension_only=False):
        """Add links between nodes ia[m] and ib[m]; returns the slice of the new link indices.

        K : stiffness [dyn/cm²], scalar or per link, ≥ 0.
        R : rest length [cm], scalar or per link, ≥ 0; None: the current length |X_b − X_a| in
            the reference configuration ``self.X``.
        tension_only : bool or per-link bool; True makes a spring that resists extension only.
        """
        ia = self._node_indices(ia, "ia")
        ib = self._node_indices(ib, "ib")
        if ia.shape != ib.shape:
            raise LampreyError(f"ia has {ia.size} entries but ib has {ib.size}; expected the same")
        m = ia.size
        same = np.flatnonzero(ia == ib)
        if len(same):
            raise LampreyError(f"link {int(same[0])} joins node {int(ia[same[0]])} to itself")
        K = _per_item(K, m, "K")
        if R is None:
            R = np.hypot(*(self.X[ib] - self.X[ia]).T)
        R = _per_item(R, m, "R")
        to = np.asarray(tension_only)
        if to.ndim == 0:
            to = np.full(m, bool(to))
        if to.shape != (m,):
            raise LampreyError(f"tension_only has shape {to.shape}; expected a scalar or ({m},)")
        kind = np.where(to.astype(bool), TENSION_ONLY, LINEAR).astype(np.int32)
        start = self.n_links
        self.link_a = np.concatenate([self.link_a, ia])
        self.link_b = np.concatenate([self.link_b, ib])
        self.link_K = np.concatenate([self.link_K, K])
        self.link_R = np.concatenate([self.link_R, R])
        self.link_kind = np.concatenate([self.link_kind, kind])
        return slice(start, self.n_links)

    def add_targets(self, nodes, K, positions=None):
        """Tether nodes to target positions; returns the slice of the new target indices.

        K : stiffness [dyn/cm²], scalar or per target, ≥ 0.
        positions : (P, 2) target positions [cm]; None: the reference positions self.X[nodes].
        """
        nodes = self._node_indices(nodes, "nodes")
        p = nodes.size
        K = _per_item(K, p, "K")
        P = self.X[nodes].copy() if positions is None else _as_positions(positions, p, "positions")
        start = self.n_targets
        self.target_node = np.concatenate([self.target_node, nodes])
        self.target_pos = np.ascontiguousarray(np.concatenate([self.target_pos, P]))
        self.target_K = np.concatenate([self.target_K, K])
        return slice(start, self.n_targets)

    def set_target_positions(self, positions, which=slice(None)):
        """Update target positions in place (prescribed motion): target_pos[which] = positions."""
        n = len(range(*which.indices(self.n_targets))) if isinstance(which, slice) else None
        if n is None:
            which = np.asarray(which)
            n = int(which.sum()) if which.dtype == bool else which.size
        P = _as_positions(positions, n, "positions")
        self.target_pos[which] = P

    # -- geometry ------------------------------------------------------------------------
    def _X(self, X, name="X"):
        return _as_positions(X, self.n_nodes, name)

    def link_lengths(self, X):
        """(M,) link lengths L = |X_b − X_a| [cm]."""
        X = self._X(X)
        if _links is None:
            return self.link_lengths_numpy(X)
        out = np.empty(self.n_links)
        _links.link_lengths(X, self.link_a, self.link_b, out)
        return out

    def link_lengths_numpy(self, X):
        """NumPy reference of :meth:`link_lengths`."""
        X = self._X(X)
        d = X[self.link_b] - X[self.link_a]
        return np.hypot(d[:, 0], d[:, 1])

    def link_rates(self, X, V):
        """(M,) rates of change of the link lengths dL/dt = n·(V_b − V_a) [cm/s], V the node velocities.

        A link of zero length gets rate 0.
        """
        X = self._X(X)
        V = self._X(V, "V")
        if _links is None:
            return self.link_rates_numpy(X, V)
        out = np.empty(self.n_links)
        _links.link_rates(X, V, self.link_a, self.link_b, out)
        return out

    def link_rates_numpy(self, X, V):
        """NumPy reference of :meth:`link_rates`."""
        X = self._X(X)
        V = self._X(V, "V")
        d = X[self.link_b] - X[self.link_a]
        dv = V[self.link_b] - V[self.link_a]
        L = np.hypot(d[:, 0], d[:, 1])
        num = (d * dv).sum(axis=1)
        return np.divide(num, L, out=np.zeros_like(L), where=L > 0)

    def link_strains(self, X):
        """(M,) engineering strains (L − R)/R (NaN for links of zero rest length)."""
        L = self.link_lengths(X)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.link_R > 0, (L - self.link_R) / np.where(self.link_R > 0, self.link_R, 1.0), np.nan)

    # -- forces --------------------------------------------------------------------------
    def _tension(self, link_tension):
        if link_tension is None:
            return None
        T = np.ascontiguousarray(link_tension, dtype=np.float64)
        if T.shape != (self.n_links,):
            raise LampreyError(f"link_tension has shape {T.shape}; expected ({self.n_links},), one per link")
        if not np.isfinite(T.sum()):
            k = int(np.flatnonzero(~np.isfinite(T))[0])
            raise LampreyError(f"link_tension[{k}] = {T[k]} is not finite")
        return T

    def _out(self, out):
        if out is None:
            return np.zeros((self.n_nodes, 2))
        if not isinstance(out, np.ndarray) or out.shape != (self.n_nodes, 2) or out.dtype != np.float64 \
                or not out.flags.c_contiguous or not out.flags.writeable:
            desc = f"shape {out.shape}, dtype {out.dtype}" if isinstance(out, np.ndarray) else type(out).__name__
            raise LampreyError(f"out must be a writeable C-contiguous float64 ({self.n_nodes}, 2) array, got {desc}")
        out.fill(0.0)
        return out

    def forces(self, X, link_tension=None, out=None):
        """(N, 2) Lagrangian force on each node [dyn/cm]: links + extra link tension + targets.

        X : (N, 2) node positions [cm] (non-finite entries raise LampreyError naming the node).
        link_tension : optional (M,) extra tension T [dyn/cm] per link (muscle force), added along
            each link: +T n on node a, −T n on node b (T > 0 pulls the ends together).
        out : optional (N, 2) float64 C-contiguous array, OVERWRITTEN with the result.
        """
        X = self._X(X)
        T = self._tension(link_tension)
        if _links is None:
            F = self.forces_numpy(X, link_tension=T)
            if out is not None:
                self._out(out)[...] = F
                return out
            return F
        out = self._out(out)
        if self.n_links:
            _links.link_forces(X, self.link_a, self.link_b, self.link_K, self.link_R, self.link_kind,
                               T, T is not None, out)
        if self.n_targets:
            _links.target_forces(X, self.target_node, self.target_pos, self.target_K, out)
        return out

    def _forces_into(self, X, out):
        """:meth:`forces` without its checks, for callers whose X (N, 2) and out are
        C-contiguous float64 arrays of the right shape with X finite (the integrator's own
        arrays): out is overwritten with the link and target forces."""
        if _links is None:
            out[...] = self.forces_numpy(X)
            return out
        out.fill(0.0)
        if self.n_links:
            _links.link_forces(X, self.link_a, self.link_b, self.link_K, self.link_R, self.link_kind,
                               None, False, out)
        if self.n_targets:
            _links.target_forces(X, self.target_node, self.target_pos, self.target_K, out)
        return out

    def forces_numpy(self, X, link_tension=None):
        """NumPy reference of :meth:`forces` (vectorised, with np.bincount)."""
        X = self._X(X)
        T = self._tension(link_tension)
        N = self.n_nodes
        d = X[self.link_b] - X[self.link_a]
        L = np.hypot(d[:, 0], d[:, 1])
        ext = L - self.link_R
        ext = np.where((self.link_kind == TENSION_ONLY) & (ext < 0), 0.0, ext)
        t = self.link_K * ext
        if T is not None:
            t = t + T
        t = np.divide(t, L, out=np.zeros_like(t), where=L > 0)
        f = t[:, None] * d
        F = np.empty((N, 2))
        for c in range(2):
            F[:, c] = np.bincount(self.link_a, f[:, c], minlength=N) - np.bincount(self.link_b, f[:, c], minlength=N)
            F[:, c] += np.bincount(self.target_node, self.target_K * (self.target_pos[:, c] - X[self.target_node, c]),
                                   minlength=N)
        return F

    def elastic_energy(self, X):
        """Elastic energy [erg/cm] Σ ½ K (L − R)² (⁺ for tension-only) + Σ ½ K_t |P − X|²."""
        X = self._X(X)
        ext = self.link_lengths(X) - self.link_R
        ext = np.where((self.link_kind == TENSION_ONLY) & (ext < 0), 0.0, ext)
        dt = self.target_pos - X[self.target_node]
        return float(0.5 * np.dot(self.link_K, ext * ext) + 0.5 * np.dot(self.target_K, (dt * dt).sum(axis=1)))

    def stiffness_matrix(self, X, link_tension=None):
        r"""Sparse (2N × 2N) stiffness matrix 𝒦 = −∂F/∂X of the link and target forces at X.

        Unknowns ordered as X.ravel(): (x_0, y_0, x_1, y_1, ...). For a link with n = d/L,
        the 2×2 block A = ∂F_a/∂d is

            A = K [(1 − R/L) I + (R/L) n nᵀ] + (T/L) (I − n nᵀ),

        (the spring term is dropped for a tension-only link in compression, L < R; it is kept
        at L = R, which is conservative for a time-step estimate), and it enters 𝒦 as
        𝒦_aa = 𝒦_bb = A, 𝒦_ab = 𝒦_ba = −A. Each target adds K_t I to its node's block.
        Symmetric; positive semi-definite when no link is compressed and T ≥ 0. Returns a
        scipy.sparse CSR matrix [dyn/cm²].
        """
        X = self._X(X)
        T = self._tension(link_tension)
        N = self.n_nodes
        d = X[self.link_b] - X[self.link_a]
        L = np.hypot(d[:, 0], d[:, 1])
        pos = L > 0
        n = np.divide(d, L[:, None], out=np.zeros_like(d), where=pos[:, None])
        ratio = np.divide(self.link_R, L, out=np.zeros_like(L), where=pos)
        Keff = np.where((self.link_kind == TENSION_ONLY) & (L < self.link_R), 0.0, self.link_K)
        nn = n[:, :, None] * n[:, None, :]
        eye = np.eye(2)[None]
        A = Keff[:, None, None] * ((1.0 - ratio)[:, None, None] * eye + ratio[:, None, None] * nn)
        if T is not None:
            tl = np.divide(T, L, out=np.zeros_like(L), where=pos)
            A = A + tl[:, None, None] * (eye - nn)
        a, b = self.link_a, self.link_b
        ci = np.arange(2)
        # block (p, q) entry (r, c) lands at (2p + r, 2q + c)
        def blocks(p, q, vals):
            rows = (2 * p[:, None, None] + ci[None, :, None]) + 0 * ci[None, None, :]
            cols = (2 * q[:, None, None] + ci[None, None, :]) + 0 * ci[None, :, None]
            return rows.ravel(), cols.ravel(), vals.ravel()
        parts = [blocks(a, a, A), blocks(b, b, A), blocks(a, b, -A), blocks(b, a, -A)]
        tn = self.target_node
        if tn.size:
            parts.append(blocks(tn, tn, self.target_K[:, None, None] * np.broadcast_to(eye, (tn.size, 2, 2))))
        rows = np.concatenate([p[0] for p in parts])
        cols = np.concatenate([p[1] for p in parts])
        vals = np.concatenate([p[2] for p in parts])
        return sp.coo_matrix((vals, (rows, cols)), shape=(2 * N, 2 * N)).tocsr()

    # -- guards --------------------------------------------------------------------------
    def check_positions(self, X):
        """None if X is a finite (N, 2) array, else a message naming the first bad node."""
        X = np.asarray(X, dtype=np.float64)
        if X.shape != (self.n_nodes, 2):
            return f"X has shape {X.shape}; expected ({self.n_nodes}, 2)"
        if math.isfinite(X.sum()):   # the common case in one reduction (the search below costs ~20×)
            return None
        return nonfinite_message(X)

    def check_strain(self, X, max_strain):
        """None if every link's |strain| (L − R)/R ≤ max_strain, else a message naming the worst link.

        Links of zero rest length are skipped. Non-finite positions give a message naming the node.
        """
        msg = self.check_positions(X)
        if msg:
            return msg
        if self.n_links == 0:
            return None
        X = np.ascontiguousarray(X, dtype=np.float64)
        R = self.link_R
        if _links is not None:   # one pass, no temporaries (the integrator calls this every few steps)
            k, s = _links.max_strain(X, self.link_a, self.link_b, R)
            if k < 0 or abs(s) <= max_strain:
                return None
            L = float(np.hypot(*(X[self.link_b[k]] - X[self.link_a[k]])))
        else:
            L = self.link_lengths(X)
            ok = R > 0
            strain = L - R  # (L − R)/R where R > 0, else 0
            np.divide(strain, R, out=strain, where=ok)
            strain[~ok] = 0.0
            k = int(np.argmax(np.abs(strain)))
            s = strain[k]
            if abs(s) <= max_strain:
                return None
            L = L[k]
        return (f"link {k} (nodes {int(self.link_a[k])}-{int(self.link_b[k])}) has strain {s:+.4g} "
                f"(length {L:.6g}, rest length {R[k]:.6g}), beyond the limit {max_strain:g}")

    # -- checkpoints ---------------------------------------------------------------------
    def state(self):
        """All the data as a dict of plain NumPy arrays (copies), e.g. for np.savez or HDF5."""
        return {k: np.array(getattr(self, k), copy=True) for k in _STATE_KEYS}

    @classmethod
    def from_state(cls, state):
        """Rebuild a Structure exactly from :meth:`state` (any mapping of the same keys, e.g. an NpzFile)."""
        missing = [k for k in _STATE_KEYS if k not in state]
        if missing:
            raise LampreyError(f"structure state lacks {', '.join(missing)}")
        s = cls(state["X"])
        s.link_a = np.ascontiguousarray(state["link_a"], dtype=np.intp)
        s.link_b = np.ascontiguousarray(state["link_b"], dtype=np.intp)
        s.link_K = np.ascontiguousarray(state["link_K"], dtype=np.float64)
        s.link_R = np.ascontiguousarray(state["link_R"], dtype=np.float64)
        s.link_kind = np.ascontiguousarray(state["link_kind"], dtype=np.int32)
        s.target_node = np.ascontiguousarray(state["target_node"], dtype=np.intp)
        s.target_pos = np.ascontiguousarray(np.reshape(state["target_pos"], (-1, 2)), dtype=np.float64)
        s.target_K = np.ascontiguousarray(state["target_K"], dtype=np.float64)
        m = s.link_a.shape[0]
        for k in ("link_b", "link_K", "link_R", "link_kind"):
            if getattr(s, k).shape != (m,):
                raise LampreyError(f"structure state: {k} has shape {getattr(s, k).shape}; expected ({m},)")
        p = s.target_node.shape[0]
        if s.target_K.shape != (p,) or s.target_pos.shape != (p, 2):
            raise LampreyError("structure state: target_node, target_pos and target_K disagree in length")
        for k in ("link_a", "link_b", "target_node"):
            a = getattr(s, k)
            if a.size and (a.min() < 0 or a.max() >= s.n_nodes):
                raise LampreyError(f"structure state: {k} holds an index outside 0..{s.n_nodes - 1}")
        return s

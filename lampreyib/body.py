r"""The lamprey body (paper §2.2, Fig. 5): three filaments of nodes joined by springs.

Geometry (MODEL.md §2)
    Length L = 4π cm. The straight rest body lies along +x: the head at (x_head, y_mid), the
    tail at (x_head + L, y_mid), arclength s measured from the head, so the animal faces −x
    and swims towards −x. A stiff **midline** of 2n links (2n + 1 nodes, spacing Δs/2) and two
    **lateral** filaments of n links (n + 1 nodes, spacing Δs = L/n) each, n = 320: lateral
    node i sits at s_i = i·Δs, offset ±w(s_i)/2 along the normal (0, 1). "Left" is the +y side,
    "right" the −y side. At the head and tail tips w = 0, so the end lateral nodes coincide
    with the end midline nodes (they are joined by zero-rest-length cross links).

Links (all per unit depth; stiffness K in dyn/cm², force = K·(extension) in dyn/cm)
    midline    midline node j – j+1                     linear, "stiff"
    lateral    lateral node i – i+1, each side           tension-only collagen; also the muscles
    cross      lateral node i – midline node 2i          linear (keeps the width)
    diagonal   lateral node i – the midline nodes at     linear: passive bending and shear
               s_i ± δ, δ = diag_span·w_max ≈ 0.25 cm    (clipped at the tips)
    tie        lateral nodes i, i+1 – midline node 2i+1  linear (holds the odd midline nodes)

Stiffness rules ("spacing-consistent": a link standing for a strip of cross-section A and
length ℓ gets K = E·A/ℓ; w_eff = max(w, floor), h_eff = w_eff/2; Δs = L/n)
    midline   K = c_mid · E · w_eff / (Δs/2)           the whole section's axial stiffness E·w
    lateral   K = c_lat · E · (w_eff/Δs) · (w_eff/w_max)^lat_exponent
    cross     K = c_cross · E · Δs / h_eff             a transverse strip of section Δs
    diagonal  K = c_diag · (E w_eff³/12) · d²Δs / (h_eff² δ⁴),  d² = δ² + h_eff²: the diagonals
              (four per station) then carry the fraction c_diag of the target EI, and a shear
              rigidity ≈ c_diag·E·w³/(3δ²) (≥ G·w = E·w/3 at the widest point, for c_diag = 0.25)
    tie       K = c_tie · E · Δs / √((Δs/2)² + h_eff²)
c_lat and lat_exponent are the calibration constants: :func:`calibrate` chooses them so that
a static bending test (:func:`bending_test`) of the passive body reproduces the flexural
rigidity EI(s) = E·w(s)³/12 of a beam of that width (per unit depth). The lateral links carry
the rest of the bending rigidity (only the convex side: they are tension-only, the concave
side goes slack), in series with the midline's compression. Why the diagonals span δ ≈ 6.5
cells (about h/2 at the widest point) rather than one: the body is thick (w ≈ 26 cells), and
one-cell diagonals are nearly transverse, which leaves the truss with almost no shear
stiffness (the lateral filaments slide along the midline instead of bending it: a first
version with one-cell diagonals was ~1000× too soft in shear). A fixed span (not one that
follows the local width) keeps the truss regular along the body; a width-following span
rounded to whole nodes made the measured EI jump by ±15 % from cell to cell.

Stiffness floor (a modelling choice)
    Every rule above uses w_eff = max(w, width_floor·w_max) instead of w, so no spring goes
    soft (K ∝ w → 0) at the tail tip and at the very head, where strain would otherwise
    concentrate. With the default floor 0.1·w_max it acts at the head tip node and on the last
    ≈ 2 % of the body (s > 0.98 L); there the measured EI is not E·w³/12 (it is compared
    separately, ``ei_errors(...)['worst_floor']``).

Stable time step: with the default constants the explicit IB limit on the paper's finest grid
(512 × 208, h = 0.184 cm) is Δt_c ≈ 1.7e-4 s (``ibsolver.stiffness_dt_limit`` on the straight
body); the fastest mode sits on the midline at s ≈ 0.11–0.16 L and is insensitive to any one
link family (scaling the midline or lateral K by 1/4 changes Δt_c by < 2 %, all the transverse
links by 1/4: +16 %).

Units: CGS (cm, g, s, dyn), 2D per unit depth.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import scipy.sparse.linalg as spla

from .errors import LampreyError, check_number
from .structure import Structure

#: body length [cm] (MODEL.md §2)
LENGTH = 4.0 * math.pi
#: overall Young's modulus of the body, 0.76 MPa in dyn/cm² (paper §2.2)
YOUNG = 7.6e6


# --------------------------------------------------------------------------- width profile
@dataclass(frozen=True)
class KernKoumoutsakos:
    """The anguilliform half-width profile of Kern & Koumoutsakos (2006), MODEL.md §2.

    All four numbers are fractions of the body length L. Half-width h(s):

        h = sqrt(2 wh s − s²)                        s < sb
        h = wh − (wh − wt) ((s − sb)/(st − sb))²     sb ≤ s < st
        h = wt (L − s)/(L − st)                      s ≥ st

    The full width is w = 2h; its maximum 2·wh is reached at s = sb (when sb = wh, as here).
    """

    wh: float = 0.04  #: maximum half-width (and radius of the round head), in L
    sb: float = 0.04  #: end of the round head, in L
    st: float = 0.95  #: start of the linear tail taper, in L
    wt: float = 0.01  #: half-width at s = st, in L

    def __post_init__(self):
        for k in ("wh", "sb", "st", "wt"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise LampreyError(f"Kern-Koumoutsakos width parameter {k} = {v!r}; expected a positive number")
        if not (self.sb <= 2 * self.wh and self.sb < self.st < 1.0):
            raise LampreyError(f"Kern-Koumoutsakos width: need sb ≤ 2 wh and sb < st < 1, got {self}")

    def half_width(self, s, length=LENGTH):
        """h(s) [cm] for s [cm] in [0, L] (0 outside)."""
        s = np.asarray(s, dtype=np.float64)
        wh, sb, st, wt = (self.wh * length, self.sb * length, self.st * length, self.wt * length)
        h = np.zeros_like(s)
        a = (s >= 0) & (s < sb)
        h[a] = np.sqrt(np.maximum(2 * wh * s[a] - s[a] ** 2, 0.0))
        b = (s >= sb) & (s < st)
        h[b] = wh - (wh - wt) * ((s[b] - sb) / (st - sb)) ** 2
        c = (s >= st) & (s <= length)
        h[c] = wt * (length - s[c]) / (length - st)
        return h

    def __call__(self, s, length=LENGTH):
        """Full width w(s) = 2 h(s) [cm]."""
        return 2.0 * self.half_width(s, length)


#: the wide body: the Kern & Koumoutsakos profile at its published proportions, 0.08 L wide
#: (1.005 cm). The study's runs before the thin body used it; kept for comparison.
KK2006 = KernKoumoutsakos()

#: greatest width [cm] of the authors' body: the height 0.2906 cm of their analysis code
#: (tytell/neuromech, CFD/makeforcecoefs.m, beside the perimeter 25.3203 cm)
THIN_WIDTH_CM = 0.2906
#: the authors' thin body (the default): the same shape scaled to a greatest width of
#: 0.2906 cm = 0.0231 L, wh = sb = 0.1453 cm, wt = wh/4. Its outline's perimeter is 25.30 cm,
#: against the authors' 25.32 cm; on the paper's finest grid (h = L/68) it is 1.6 cells wide.
THIN = KernKoumoutsakos(wh=0.5 * THIN_WIDTH_CM / LENGTH, sb=0.5 * THIN_WIDTH_CM / LENGTH, st=0.95,
                        wt=0.125 * THIN_WIDTH_CM / LENGTH)

#: the named width profiles (``BodyConfig.width_profile``)
WIDTH_PROFILES = {"thin": THIN, "wide": KK2006}

#: the calibrated lateral constants (c_lat, lat_exponent) of each named profile with the other
#: defaults of :class:`BodyConfig` (:func:`calibrate`; the Body chapter prints its EI errors):
#: thin 0.4302, 0.2759 (median |EI error| 1.8 % over the active body outside the floor);
#: wide 0.4684, 0.4906 (0.8 %)
LATERAL_CONSTANTS = {"thin": (0.4302, 0.2759), "wide": (0.4684, 0.4906)}


def _check_positive(name, v, allow_zero=False):
    return check_number("body parameter", name, v, allow_zero=allow_zero)


# --------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class BodyConfig:
    """Every parameter of the body; the defaults are the reference lamprey (MODEL.md §2).

    Geometry
        length        body length L [cm]; 4π (12.566 cm)
        n_segments    lateral links per side n (muscle segments); the midline has 2n links; 320
        width_profile 'thin' (the default: the authors' body, 0.2906 cm wide, :data:`THIN`) or
                      'wide' (the same shape 0.08 L wide, :data:`KK2006`, the body of the runs
                      made before the thin one): the width, and the calibrated lateral constants
        width         None (the named profile) or a callable ``width(s)`` giving the full width
                      w [cm] for an array of arclengths s [cm] in [0, L]; must be finite, ≥ 0,
                      and > 0 inside the body (then calibrate c_lat and lat_exponent for it)
        x_head, y_mid head position [cm]; the body lies along +x from there
    Material
        E             Young's modulus of the body [dyn/cm²]; 7.6e6 (0.76 MPa, paper §2.2)
        rho           density [g/cm³] for the mass; 1 (neutrally buoyant)
    Stiffness rules (see the module docstring; dimensionless factors)
        c_lat         lateral (collagen) strip thickness / w_eff, and
        lat_exponent  its taper exponent: the calibration constants; None (the default): the
                      named profile's, from :func:`calibrate` (:data:`LATERAL_CONSTANTS`)
        c_mid         midline: fraction of the section's axial stiffness E·w; 1
        c_cross       cross links: factor on E·Δs/h_eff; 1
        c_diag        diagonal links: their share of the target EI; 0.25
        diag_span     axial span δ of the diagonals, in w_max; 0.25 (≈ 6.5 cells)
        c_tie         ties (odd midline node to its lateral neighbours): factor on E·Δs/d; 0.5
        width_floor   stiffness floor: w_eff = max(w, width_floor·w_max); 0.1
    Muscles
        head_passive  passive head fraction of L: segments whose midpoint lies at s < 0.12 L
                      carry no muscle force (38 of 320 per side); 0.12 (paper §2.2)
        taper rule    taper_i = w(s_i^mid)/w_max at each muscle's midpoint (the authors' scripts)
    """

    length: float = LENGTH
    n_segments: int = 320
    width_profile: str = "thin"
    width: Optional[Callable] = None
    x_head: float = 0.0
    y_mid: float = 0.0
    E: float = YOUNG
    rho: float = 1.0
    c_lat: Optional[float] = None
    lat_exponent: Optional[float] = None
    c_mid: float = 1.0
    c_cross: float = 1.0
    c_diag: float = 0.25
    c_tie: float = 0.5
    diag_span: float = 0.25
    width_floor: float = 0.1
    head_passive: float = 0.12

    def __post_init__(self):
        _check_positive("length", self.length)
        if isinstance(self.n_segments, bool) or int(self.n_segments) != self.n_segments or self.n_segments < 2:
            raise LampreyError(f"body parameter n_segments = {self.n_segments!r}; expected an integer ≥ 2")
        if self.width_profile not in WIDTH_PROFILES:
            raise LampreyError(f"body parameter width_profile = {self.width_profile!r}; expected one of "
                               f"{', '.join(map(repr, WIDTH_PROFILES))}")
        for k in ("E", "rho", "c_mid", "diag_span"):
            _check_positive(k, getattr(self, k))
        if self.c_lat is not None:
            _check_positive("c_lat", self.c_lat)
        for k in ("c_cross", "c_diag", "c_tie", "width_floor"):
            _check_positive(k, getattr(self, k), allow_zero=True)
        if self.width_floor > 1:
            raise LampreyError(f"body parameter width_floor = {self.width_floor!r}; expected a fraction in [0, 1]")
        _check_positive("head_passive", self.head_passive, allow_zero=True)
        if self.head_passive >= 1:
            raise LampreyError(f"body parameter head_passive = {self.head_passive!r}; expected a fraction in [0, 1)")
        for k in ("x_head", "y_mid"):
            check_number("body parameter", k, getattr(self, k), positive=False)
        if self.lat_exponent is not None:
            check_number("body parameter", "lat_exponent", self.lat_exponent, positive=False)
        if self.width is not None and not callable(self.width):
            raise LampreyError(f"body parameter width must be None or a callable width(s), got {type(self.width).__name__}")

    def replace(self, **changes) -> "BodyConfig":
        return dataclasses.replace(self, **changes)

    def lateral_constants(self):
        """(c_lat, lat_exponent): the configured ones, or the named profile's calibrated ones."""
        c0, e0 = LATERAL_CONSTANTS[self.width_profile]
        return (c0 if self.c_lat is None else float(self.c_lat),
                e0 if self.lat_exponent is None else float(self.lat_exponent))

    def width_of(self, s):
        """Full width w(s) [cm] at arclengths s [cm], checked finite and ≥ 0."""
        s = np.asarray(s, dtype=np.float64)
        if self.width is None:
            return WIDTH_PROFILES[self.width_profile](s, self.length)
        try:
            w = np.asarray(self.width(s), dtype=np.float64)
        except LampreyError:
            raise
        except Exception as exc:  # a user function failing is bad input
            raise LampreyError(f"width function failed: {type(exc).__name__}: {exc}") from None
        if w.shape != s.shape:
            w = np.broadcast_to(w, s.shape).astype(np.float64) if w.ndim == 0 else w
        if w.shape != s.shape:
            raise LampreyError(f"width function returned shape {w.shape} for arclengths of shape {s.shape}")
        bad = ~np.isfinite(w)
        if bad.any():
            k = int(np.flatnonzero(bad.ravel())[0])
            raise LampreyError(f"width function is not finite at s = {s.ravel()[k]:.6g} cm (w = {w.ravel()[k]})")
        if (w < 0).any():
            k = int(np.flatnonzero((w < 0).ravel())[0])
            raise LampreyError(f"width function is negative at s = {s.ravel()[k]:.6g} cm (w = {w.ravel()[k]:.6g})")
        return w


# --------------------------------------------------------------------------- the body
@dataclass
class Body:
    """The built body: a :class:`Structure` plus the metadata the swimmer needs.

    Node indices (into ``structure.X``): ``midline`` (2n+1,), ``left`` (n+1,), ``right`` (n+1,),
    in order of arclength from the head. Link slices (into the structure's link arrays):
    ``links[name]`` for name in midline, left, right, cross_left, cross_right, diag_left,
    diag_right. The muscles are the lateral links: ``muscle_left = links['left']`` and
    ``muscle_right = links['right']``; muscle i (0 ≤ i < n) joins lateral nodes i and i+1.

    Per-muscle arrays (n,), the same on both sides: ``s_muscle`` midpoint arclength [cm],
    ``L0`` rest length [cm] (the link length in the straight body), ``taper`` = w(s_muscle)/w_max,
    ``active`` (bool; False for the passive head), ``n_passive``.
    Per-node: ``s_node`` (N,) reference arclength of every node, ``mass_weights`` (N,) [g/cm]:
    ρ·w·ds on the midline nodes (trapezoid rule), 0 on the lateral nodes; they sum to ``mass``
    and give the width-weighted centre of mass (:meth:`centre_of_mass`).
    Scalars: ``length``, ``w_max`` [cm], ``area`` [cm²] (= ∫w ds), ``mass`` [g/cm] (ρ·area,
    per unit depth), ``perimeter`` [cm] (length of the outline), ``ds`` (= L/n) [cm].
    """

    config: BodyConfig
    structure: Structure
    midline: np.ndarray
    left: np.ndarray
    right: np.ndarray
    links: dict
    s_mid: np.ndarray
    s_lat: np.ndarray
    w_mid: np.ndarray
    w_lat: np.ndarray
    s_node: np.ndarray
    s_muscle: np.ndarray
    L0: np.ndarray
    taper: np.ndarray
    active: np.ndarray
    mass_weights: np.ndarray
    length: float
    ds: float
    w_max: float
    area: float
    mass: float
    perimeter: float
    swim_direction: np.ndarray = field(default_factory=lambda: np.array([-1.0, 0.0]))

    @property
    def n_segments(self):
        return self.s_muscle.shape[0]

    @property
    def n_passive(self):
        return int((~self.active).sum())

    @property
    def muscle_left(self):
        return self.links["left"]

    @property
    def muscle_right(self):
        return self.links["right"]

    @property
    def X0(self):
        """(N, 2) straight rest positions [cm] (a view of structure.X)."""
        return self.structure.X

    def centre_of_mass(self, X):
        """Width-weighted centre of mass (2,) [cm] of positions X (N, 2)."""
        X = np.asarray(X, dtype=np.float64)
        return self.mass_weights @ X / self.mass

    def link_groups(self):
        """(M,) array of group names per link (for plotting)."""
        g = np.empty(self.structure.n_links, dtype=object)
        for k, sl in self.links.items():
            g[sl] = k
        return g

    def max_stiffness(self):
        """(K, link index, group) of the stiffest link: it sets the explicit IB time step."""
        k = int(np.argmax(self.structure.link_K))
        return float(self.structure.link_K[k]), k, self.link_groups()[k]

    def __repr__(self):
        return (f"Body(L={self.length:.4g} cm, {self.structure.n_nodes} nodes, {self.structure.n_links} links, "
                f"{self.n_segments} muscles per side, {self.n_passive} passive)")


def _outline_perimeter(cfg, n=20001):
    """Length [cm] of the body outline (both edges), on an arclength grid clustered at the ends."""
    u = np.linspace(0.0, np.pi, n)
    s = 0.5 * cfg.length * (1 - np.cos(u))
    h = 0.5 * cfg.width_of(s)
    seg = np.hypot(np.diff(s), np.diff(h)).sum()
    # the two edges, plus the gaps at the ends if the width there is not zero
    return float(2 * seg + h[0] * 2 + h[-1] * 2)


def node_outline_perimeter(body, X=None):
    """Length [cm] of the outline through the nodes, as the authors measure it: from the head
    tip along one side's lateral nodes to the tail tip and back along the other side's (where
    the width is zero the end lateral nodes are the tips). X: node positions (default: the
    straight rest body)."""
    X = body.X0 if X is None else np.asarray(X, dtype=np.float64)
    ring = np.concatenate([body.left, body.right[::-1], body.left[:1]])
    P = X[ring]
    return float(np.hypot(*np.diff(P, axis=0).T).sum())


def _area(cfg, n=20001):
    """∫ w ds [cm²] (composite trapezoid on an arclength grid clustered at the ends)."""
    u = np.linspace(0.0, np.pi, n)
    s = 0.5 * cfg.length * (1 - np.cos(u))
    return float(np.trapezoid(cfg.width_of(s), s)) if hasattr(np, "trapezoid") else float(np.trapz(cfg.width_of(s), s))


def build_body(config: BodyConfig | None = None) -> Body:
    """Build the body of MODEL.md §2 (paper Fig. 5) from ``config`` (default: the reference)."""
    cfg = BodyConfig() if config is None else config
    if not isinstance(cfg, BodyConfig):
        raise LampreyError(f"build_body expects a BodyConfig, got {type(cfg).__name__}")
    n = int(cfg.n_segments)
    Lb = float(cfg.length)
    ds = Lb / n
    s_mid = np.linspace(0.0, Lb, 2 * n + 1)
    s_lat = np.linspace(0.0, Lb, n + 1)
    w_mid = cfg.width_of(s_mid)
    w_lat = w_mid[::2].copy()
    # maximum width: over a fine grid and the nodes
    s_fine = np.linspace(0.0, Lb, 40 * n + 1)
    w_max = float(max(cfg.width_of(s_fine).max(), w_mid.max()))
    if not w_max > 0:
        raise LampreyError("width function is zero everywhere; a body needs a positive width")
    if (w_lat[1:-1] <= 0).any():
        k = int(np.flatnonzero(w_lat[1:-1] <= 0)[0]) + 1
        raise LampreyError(f"width function is zero at s = {s_lat[k]:.6g} cm inside the body; expected w > 0 there")
    floor = cfg.width_floor * w_max
    weff = lambda w: np.maximum(w, floor)  # noqa: E731

    # nodes: midline, left (+y), right (-y)
    nm, nl = 2 * n + 1, n + 1
    X = np.empty((nm + 2 * nl, 2))
    X[:nm, 0] = cfg.x_head + s_mid
    X[:nm, 1] = cfg.y_mid
    X[nm:nm + nl, 0] = cfg.x_head + s_lat
    X[nm:nm + nl, 1] = cfg.y_mid + 0.5 * w_lat
    X[nm + nl:, 0] = cfg.x_head + s_lat
    X[nm + nl:, 1] = cfg.y_mid - 0.5 * w_lat
    midline = np.arange(nm)
    left = nm + np.arange(nl)
    right = nm + nl + np.arange(nl)
    st = Structure(X)
    E = cfg.E
    links = {}
    # midline: 2n links of length ds/2, K = c_mid E w_eff/(ds/2) at the link midpoint
    s_ml = 0.5 * (s_mid[:-1] + s_mid[1:])
    links["midline"] = st.add_links(midline[:-1], midline[1:], cfg.c_mid * E * weff(cfg.width_of(s_ml)) / (0.5 * ds))
    # lateral collagen (tension-only), also the muscles
    s_mus = 0.5 * (s_lat[:-1] + s_lat[1:])
    w_mus = cfg.width_of(s_mus)
    c_lat, lat_exp = cfg.lateral_constants()
    K_lat = c_lat * E * weff(w_mus) / ds * (weff(w_mus) / w_max) ** lat_exp
    links["left"] = st.add_links(left[:-1], left[1:], K_lat, tension_only=True)
    links["right"] = st.add_links(right[:-1], right[1:], K_lat, tension_only=True)
    # cross links lateral i - midline 2i
    K_cross = cfg.c_cross * E * ds / (0.5 * weff(w_lat))
    links["cross_left"] = st.add_links(left, midline[::2], K_cross)
    links["cross_right"] = st.add_links(right, midline[::2], K_cross)
    # diagonals: lateral i - midline nodes at s_i ± δ, δ = diag_span·w_max (clipped at the tips);
    # K such that their share of the bending rigidity is c_diag·E·w_eff³/12 (see the docstring)
    m = max(1, int(round(2.0 * cfg.diag_span * w_max / ds)))
    delta = 0.5 * ds * m
    h_eff = 0.5 * weff(w_lat)
    i_all = np.arange(n + 1)
    fwd = np.minimum(2 * i_all + m, 2 * n)
    bwd = np.maximum(2 * i_all - m, 0)
    keep_f = fwd != 2 * i_all
    keep_b = bwd != 2 * i_all
    lat_i = np.concatenate([i_all[keep_f], i_all[keep_b]])
    mid_j = np.concatenate([fwd[keep_f], bwd[keep_b]])
    he = h_eff[lat_i]
    K_diag = cfg.c_diag * (E * (2 * he) ** 3 / 12.0) * (delta ** 2 + he ** 2) * ds / (he ** 2 * delta ** 4)
    links["diag_left"] = st.add_links(left[lat_i], midline[mid_j], K_diag)
    links["diag_right"] = st.add_links(right[lat_i], midline[mid_j], K_diag)
    # ties: each odd midline node 2i+1 to lateral nodes i and i+1 (holds the odd midline nodes)
    odd = midline[1::2]
    ia = np.concatenate([i_all[:-1], i_all[1:]])
    w_t = np.concatenate([w_lat[:-1], w_lat[1:]])
    K_tie = cfg.c_tie * E * ds / np.hypot(0.5 * ds, 0.5 * weff(w_t))
    links["tie_left"] = st.add_links(left[ia], np.concatenate([odd, odd]), K_tie)
    links["tie_right"] = st.add_links(right[ia], np.concatenate([odd, odd]), K_tie)

    L0 = st.link_R[links["left"]].copy()
    taper = w_mus / w_max
    active = s_mus >= cfg.head_passive * Lb
    s_node = np.concatenate([s_mid, s_lat, s_lat])
    # width-weighted mass on the midline nodes, trapezoid rule
    dsm = np.full(nm, 0.5 * ds)
    dsm[0] = dsm[-1] = 0.25 * ds
    mw = np.zeros(st.n_nodes)
    mw[:nm] = cfg.rho * w_mid * dsm
    area = _area(cfg)
    # scale the weights so that they sum to the accurate mass (the trapezoid misses the √s head)
    mw *= cfg.rho * area / mw.sum()
    return Body(config=cfg, structure=st, midline=midline, left=left, right=right, links=links,
                s_mid=s_mid, s_lat=s_lat, w_mid=w_mid, w_lat=w_lat, s_node=s_node, s_muscle=s_mus,
                L0=L0, taper=taper, active=active, mass_weights=mw, length=Lb, ds=ds, w_max=w_max,
                area=area, mass=cfg.rho * area, perimeter=_outline_perimeter(cfg))


def target_EI(body_or_config, s):
    """Target flexural rigidity E·w(s)³/12 [dyn·cm²/cm] of a beam of the local width (per unit depth)."""
    cfg = body_or_config.config if isinstance(body_or_config, Body) else body_or_config
    return cfg.E * cfg.width_of(s) ** 3 / 12.0


# --------------------------------------------------------------------------- bending test
def _arc_guess(body, kappa):
    """Positions of the body wrapped with uniform curvature kappa (plane sections, inextensible midline)."""
    cfg = body.config
    s = body.s_node
    off = body.X0[:, 1] - cfg.y_mid  # signed normal offset
    if kappa == 0:
        return body.X0.copy()
    R = 1.0 / kappa
    th = s * kappa
    X = np.empty_like(body.X0)
    # curve towards +y: centre at (x_head, y_mid + R)
    X[:, 0] = cfg.x_head + (R - off) * np.sin(th)
    X[:, 1] = cfg.y_mid + R - (R - off) * np.cos(th)
    return X


def bending_loads(body, kappa0):
    """(N, 2) dead transverse loads on the midline nodes whose bending moment is M(s) = κ0·E·w³/12.

    For transverse loads F_j at midline nodes s_j (spacing h), the moment at node j of the loads
    ahead of it is Σ_{k<j} F_k (s_j − s_k), so F_j = (M_{j+1} − 2 M_j + M_{j−1})/h with
    M_{−1} = M_{2n+1} = 0. Because M = 0 at both tips (w = 0 there), the loads have zero total
    force and zero total moment (exactly, to round-off): a self-equilibrated free-body test.
    """
    h = body.ds / 2
    M = kappa0 * target_EI(body, body.s_mid)
    Mp = np.concatenate([[0.0], M, [0.0]])
    F = np.zeros((body.structure.n_nodes, 2))
    F[body.midline, 1] = (Mp[2:] - 2 * Mp[1:-1] + Mp[:-2]) / h
    return F


def internal_moment(body, X, s_cut, pivot):
    """Bending moment [dyn·cm/cm] carried across cuts of the body at arclengths s_cut.

    A node belongs to the head side of a cut when its reference arclength is ≤ s_cut. The
    moment is the sum, over the links crossing the cut, of the moment about node ``pivot`` (one
    per cut; a midline node at the cut) of the link force on the head-side end: in equilibrium
    it balances the moment of the external loads ahead of the cut. Positive when it bends the
    body towards +y (the convention of :func:`bending_loads` with κ0 > 0).
    """
    st = body.structure
    F_link = _link_force_vectors(st, X)  # force on end a; on end b it is −F_link
    sa, sb = body.s_node[st.link_a], body.s_node[st.link_b]
    s_cut = np.atleast_1d(s_cut)
    pivot = np.broadcast_to(np.atleast_1d(pivot), s_cut.shape)
    out = np.empty(s_cut.shape)
    eps = 1e-9 * body.length
    for q, (sc, pv) in enumerate(zip(s_cut, pivot)):
        p = X[pv]
        c1 = (sa <= sc + eps) & (sb > sc + eps)  # a head-side, b tail-side
        c2 = (sb <= sc + eps) & (sa > sc + eps)
        ra, fa = X[st.link_a[c1]] - p, F_link[c1]
        rb, fb = X[st.link_b[c2]] - p, -F_link[c2]
        out[q] = (ra[:, 0] * fa[:, 1] - ra[:, 1] * fa[:, 0]).sum() + (rb[:, 0] * fb[:, 1] - rb[:, 1] * fb[:, 0]).sum()
    return out


def _link_force_vectors(st, X):
    d = X[st.link_b] - X[st.link_a]
    L = np.hypot(d[:, 0], d[:, 1])
    ext = L - st.link_R
    ext = np.where((st.link_kind == 1) & (ext < 0), 0.0, ext)
    t = np.divide(st.link_K * ext, L, out=np.zeros_like(L), where=L > 0)
    return t[:, None] * d


def section_curvature(body, X, window=None):
    """Curvature κ_i [1/cm] of cell i (0..n−1) from the rotation of sections, over a window.

    A section is the chord from the right to the left lateral node of a station; a bent beam
    whose plane sections stay plane (Euler–Bernoulli) rotates them by κ·ds. κ_i = (φ_{i+r+1} −
    φ_{i−r})/ℓ, ℓ the midline length between those two stations: the mean curvature of the
    2r+1 cells centred on cell i. window = 2r+1 cells; None: the span of the diagonal links
    (≈ 6.5 cells by default, rounded to an odd number), the period of the truss's short-scale
    end effects, which a single-cell measure would pick up. Positive when bending towards +y;
    NaN where the window leaves the body or reaches a zero-width tip.
    """
    cfg = body.config
    if window is None:
        window = max(1, int(round(cfg.diag_span * body.w_max / body.ds)))
    r = max(0, (int(window) - 1) // 2)
    d = X[body.left] - X[body.right]
    with np.errstate(invalid="ignore"):
        phi = np.arctan2(-d[:, 0], d[:, 1])
    phi[body.w_lat <= 0] = np.nan
    P = X[body.midline]
    seg = np.hypot(*np.diff(P, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(seg[0::2] + seg[1::2])])  # midline arclength at stations
    n = body.n_segments
    out = np.full(n, np.nan)
    i = np.arange(n)
    lo, hi = i - r, i + r + 1
    ok = (lo >= 0) & (hi <= n)
    out[ok] = (phi[hi[ok]] - phi[lo[ok]]) / (arc[hi[ok]] - arc[lo[ok]])
    return out


def midline_curvature(body, X, window=None):
    """Midline curvature [1/cm] at the cell centres, from the midline tangent over ±window.

    κ at the centre of cell i = (angle of the midline chord from the cell centre to the node
    `window` cells ahead − angle of the chord from the node `window` cells behind to the
    centre) / (window·Δs). window=None: the local half-width in cells, round(w/(2Δs)), at least
    1 — the body is a thick truss (w ≈ 26 cells), and node-scale curvature mixes in the local
    compliance of single midline nodes; at the scale of the width it is the beam's curvature.
    Cells whose window leaves the body give NaN.
    """
    n = body.n_segments
    P = X[body.midline]
    out = np.full(n, np.nan)
    for i in range(n):
        k = max(1, int(round(0.5 * body.w_lat[i] / body.ds))) if window is None else int(window)
        c = 2 * i + 1
        a, bb = c - 2 * k, c + 2 * k
        if a < 0 or bb > 2 * n:
            continue
        t1 = P[c] - P[a]
        t2 = P[bb] - P[c]
        dth = math.atan2(t1[0] * t2[1] - t1[1] * t2[0], t1[0] * t2[0] + t1[1] * t2[1])
        out[i] = dth / (0.5 * (np.hypot(*t1) + np.hypot(*t2)))
    return out


def solve_static(body, F_ext, X_guess=None, tol=1e-10, maxiter=30):
    """Static equilibrium F_int(X) + F_ext = 0 of the free body (dead loads F_ext).

    The three rigid-body modes are removed by fixing x and y of the middle midline node and y of
    the midline node at 3L/4 (a statically determinate support: F_ext must be self-equilibrated,
    and then the reactions vanish to round-off). The tension-only links make the problem piecewise linear, and a plain
    Newton iteration can stall when a cell's two lateral links are momentarily both slack (a
    hinge with zero tangent stiffness). So: (1) a primal active-set iteration on the
    small-displacement problem — solve K_A u = F_ext with the slack tension-only links removed
    from the reference stiffness matrix, update the slack set from the strains of X0 + u, repeat
    until it stops changing (2–3 solves); (2) Newton polish of the full nonlinear forces from
    there, with the exact Jacobian :meth:`Structure.stiffness_matrix`, kept only while it
    reduces the residual. Returns (X, info) with info = {iterations, active_set_passes,
    residual} (residual: Σ|F_int + F_ext| over free DOFs / Σ|F_ext|).
    """
    st = body.structure
    N = st.n_nodes
    X0 = body.X0
    j0 = body.midline[len(body.midline) // 2]
    j1 = body.midline[(3 * len(body.midline)) // 4]
    fixed = np.array([2 * j0, 2 * j0 + 1, 2 * j1 + 1])
    free = np.setdiff1d(np.arange(2 * N), fixed)
    scale = max(np.abs(F_ext).sum(), 1e-300)
    Fe = F_ext.ravel()
    to = st.link_kind == 1

    def residual(X):
        return np.abs((st.forces(X).ravel() + Fe)[free]).sum() / scale

    # (1) active set on the linearised problem
    if X_guess is not None:
        taut = st.link_lengths(X_guess) >= st.link_R
    else:
        taut = np.ones(st.n_links, dtype=bool)
    work = Structure.from_state(st.state())
    passes = 0
    for passes in range(1, maxiter + 1):
        work.link_K = np.where(to & ~taut, 0.0, st.link_K)
        K = work.stiffness_matrix(X0).tocsr()[free][:, free]
        u = np.zeros(2 * N)
        u[free] = spla.spsolve(K.tocsc(), Fe[free])
        X = X0 + u.reshape(N, 2)
        new = st.link_lengths(X) >= st.link_R
        if np.array_equal(new | ~to, taut | ~to):
            break
        taut = new
    else:
        raise LampreyError(f"static solve: the slack set of the tension-only links did not settle in {maxiter} passes")
    # (2) Newton polish of the geometric nonlinearity
    res = residual(X)
    it = 0
    for it in range(1, maxiter + 1):
        if res < tol:
            break
        R = (st.forces(X).ravel() + Fe)[free]
        K = st.stiffness_matrix(X).tocsr()[free][:, free]
        Xf = X.ravel().copy()
        Xf[free] += spla.spsolve(K.tocsc(), R)
        Xn = Xf.reshape(N, 2)
        rn = residual(Xn)
        if not rn < res:
            break
        X, res = Xn, rn
    return X, {"iterations": it, "active_set_passes": passes, "residual": float(res)}


def bending_test(body, kappa0=1e-3, sign=+1):
    """Static bending test of the passive body alone (no fluid): measured vs target EI(s).

    Loads: dead transverse forces on the midline nodes whose bending moment is
    M(s) = κ0·E·w(s)³/12 (:func:`bending_loads`), so that a body with exactly the target
    rigidity bends to the uniform curvature κ0. Solve the equilibrium (:func:`solve_static`),
    then in every cell i measure the internal moment M_i carried by the links across the cut
    through the cell centre (:func:`internal_moment`, about the midline node 2i+1) and the
    cell's curvature κ_i from the rotation of its end sections (:func:`section_curvature`):
    EI_measured = M_i/κ_i at s = (i + ½)Δs. ``EI_midline`` uses the midline curvature over a
    window of one half-width instead (:func:`midline_curvature`), a cross-check.

    κ0 = 1e-3 /cm keeps the link strains below ≈ 1e-3 (linear regime; the geometric
    nonlinearity is O(κ0·L) ≈ 1 %, and is solved exactly); sign = ±1 bends towards ±y (the
    tension-only lateral links make the response bilinear: only the convex side's collagen
    works). Returns a dict with s (cell centres [cm]), EI_measured, EI_midline, EI_target,
    rel_error (EI_measured/EI_target − 1), kappa, kappa_midline, moment, X (the bent shape),
    iterations, active_set_passes, residual.
    """
    if not (isinstance(kappa0, (int, float)) and np.isfinite(kappa0) and kappa0 > 0):
        raise LampreyError(f"bending_test: kappa0 = {kappa0!r}; expected a positive curvature")
    k0 = float(sign) * kappa0
    F = bending_loads(body, k0)
    X, info = solve_static(body, F, X_guess=_arc_guess(body, k0))
    s = body.s_muscle
    M = internal_moment(body, X, s, body.midline[1::2])
    kap = section_curvature(body, X)
    kml = midline_curvature(body, X)
    EIt = target_EI(body, s)
    with np.errstate(divide="ignore", invalid="ignore"):
        EIm = M / kap
        EIml = M / kml
        rel = EIm / EIt - 1.0
    return {"s": s, "EI_measured": EIm, "EI_midline": EIml, "EI_target": EIt, "rel_error": rel,
            "kappa": kap, "kappa_midline": kml, "moment": M, "X": X, "kappa0": k0, **info}


def active_mask(body, s, exclude_floor=True):
    """Stations s in the active body (s ≥ head_passive·L), optionally outside the stiffness floor."""
    cfg = body.config
    m = s >= cfg.head_passive * body.length
    if exclude_floor:
        m &= cfg.width_of(s) > cfg.width_floor * body.w_max
    return m


def ei_errors(body, test=None):
    """Median and worst |relative EI error| over the active body outside the floor, and inside the floor."""
    t = bending_test(body) if test is None else test
    m = active_mask(body, t["s"])
    e = np.abs(t["rel_error"])
    fl = (t["s"] >= body.config.head_passive * body.length) & ~m
    m &= np.isfinite(e)
    fl &= np.isfinite(e)
    k = int(np.flatnonzero(m)[np.argmax(e[m])])
    return {"median": float(np.median(e[m])), "p90": float(np.percentile(e[m], 90)), "worst": float(e[k]),
            "s_worst": float(t["s"][k]), "signed_median": float(np.median(t["rel_error"][m])),
            "worst_floor": float(e[fl].max()) if fl.any() else 0.0, "n_cells": int(m.sum())}


def _log_ratio(cfg):
    b = build_body(cfg)
    t = bending_test(b)
    m = active_mask(b, t["s"]) & np.isfinite(t["EI_measured"]) & (t["EI_measured"] > 0)
    return np.log(t["EI_measured"][m] / t["EI_target"][m])


def calibrate(config: BodyConfig | None = None, tol=1e-4, maxiter=8):
    """Choose the lateral stiffness scale c_lat and taper exponent lat_exponent so that the
    measured EI(s) of :func:`bending_test` matches E·w³/12 over the active body.

    Least squares on log(EI_measured/EI_target) at the cells of the active body outside the
    stiffness floor, by Gauss–Newton in (log c_lat, lat_exponent) with a finite-difference
    Jacobian (three bending tests per iteration, ~0.3 s each). Stops when both updates are below
    ``tol``. Returns the calibrated BodyConfig; its errors are ``ei_errors(build_body(cfg))``.
    """
    cfg = BodyConfig() if config is None else config
    c_lat0, lat_exp0 = cfg.lateral_constants()
    x = np.array([math.log(c_lat0), lat_exp0])

    def cfg_of(v):
        return cfg.replace(c_lat=float(math.exp(v[0])), lat_exponent=float(v[1]))

    h = 1e-3
    for _ in range(maxiter):
        r0 = _log_ratio(cfg_of(x))
        J = np.column_stack([(_log_ratio(cfg_of(x + h * e)) - r0) / h for e in np.eye(2)])
        dx = np.linalg.lstsq(J, -r0, rcond=None)[0]
        x = x + dx
        if np.all(np.abs(dx) < tol):
            return cfg_of(x)
    raise LampreyError(f"calibrate: no convergence after {maxiter} Gauss-Newton steps (last step {dx})")


def summary(body):
    """A few lines describing the body (counts, stiffness ranges, mass), for the CLI and the book."""
    st = body.structure
    lines = [repr(body),
             f"w_max = {body.w_max:.4f} cm, area = {body.area:.4f} cm², mass = {body.mass:.4f} g/cm, "
             f"perimeter = {body.perimeter:.4f} cm"]
    for k, sl in body.links.items():
        K = st.link_K[sl]
        lines.append(f"  {k:12s} {K.size:4d} links  K = {K.min():.4g} … {K.max():.4g} dyn/cm²")
    Kmax, k, g = body.max_stiffness()
    lines.append(f"stiffest link: {k} ({g}), K = {Kmax:.4g} dyn/cm²")
    return "\n".join(lines)


def _strength(what, c):
    """A regularisation's strength c as a float, refused unless finite and ≥ 0."""
    c = float(c)
    if not (c >= 0.0 and np.isfinite(c)):
        raise LampreyError(f"{what} c = {c!r}; expected a finite number >= 0")
    return c


class SpacingRegulariser:
    """A penalty on differences between the strains of neighbouring lateral links: a
    numerical regularisation of the lateral filaments (off by default).

    Why. The lateral links carry the muscles, and in compression nothing in the body resists a
    pattern in which neighbouring links alternate between longer and shorter (the collagen is
    tension-only, and without length dependence a muscle's force does not depend on its
    length). The immersed-boundary interpolation moves the nodes with small errors that repeat
    with the grid spacing h, and such a pattern (period h along the side) builds up in the
    active, shortened parts of the body, more so on finer grids, where fewer nodes share a cell.

    What. With ε_i = ℓ_i/L0_i − 1 the strain of lateral link i (in order along a side), the
    energy (per unit depth)

        E = Σ_i (k_{i+½}/2) (ε_{i+1} − ε_i)²,   k_{i+½} = c (K_i L0_i² + K_{i+1} L0_{i+1}²)/8,

    with K_i the link's collagen stiffness, gives each lateral link the tension
    T_i = ∂E/∂ℓ_i = [k_{i−½}(ε_i − ε_{i−1}) − k_{i+½}(ε_{i+1} − ε_i)] / L0_i. It is zero for a
    uniform strain, and under a smooth strain its tension scales with the strain's second
    derivative times the link length squared; it resists an alternating pattern of the links
    (ε_i = ±δ) with c times the tension that the collagen puts up against a stretch δ. Being
    a tension along each link, equal and opposite on its two nodes, it keeps the body a free
    swimmer (zero net force and torque).

    c : the dimensionless strength (``numerics.lateral_spacing_c``); 0 turns it off.
    """

    def __init__(self, body, c):
        self.c = _strength("lateral spacing regularisation", c)
        st = body.structure
        sides = [np.arange(st.n_links)[body.links["left"]], np.arange(st.n_links)[body.links["right"]]]
        self.links = np.concatenate(sides)
        # pairs (a, b) of neighbouring links along a side, as positions in self.links
        n0 = sides[0].size
        pa = np.concatenate([np.arange(n0 - 1), n0 + np.arange(sides[1].size - 1)])
        self._pa, self._pb = pa, pa + 1
        K = st.link_K[self.links]
        self.L0 = st.link_R[self.links].copy()
        KL2 = K * self.L0 ** 2
        self.k_pair = c * (KL2[pa] + KL2[pa + 1]) / 8.0
        self._st = st
        self._T = np.zeros(st.n_links)

    def _strain_jumps(self, X):
        """ε_{i+1} − ε_i for every pair of neighbouring lateral links."""
        eps = self._st.link_lengths(X)[self.links] / self.L0 - 1.0
        return eps[self._pb] - eps[self._pa]

    def tension(self, X, out=None):
        """(M,) tension [dyn/cm] on every link of the structure (zero off the lateral links)."""
        T = self._T if out is None else out
        T[...] = 0.0
        if self.c == 0.0:
            return T
        q = self.k_pair * self._strain_jumps(X)   # k_{i+½}(ε_{i+1} − ε_i) per pair
        t = np.zeros(self.links.size)
        t[self._pb] += q   # + k_{i−½}(ε_i − ε_{i−1}) on link b = i (each link is b of one pair at most)
        t[self._pa] -= q   # − k_{i+½}(ε_{i+1} − ε_i) on link a = i
        T[self.links] = t / self.L0
        return T

    def energy(self, X):
        """E [erg/cm] of the positions X."""
        if self.c == 0.0:
            return 0.0
        d = self._strain_jumps(X)
        return float(0.5 * np.sum(self.k_pair * d * d))


class SpineBending:
    """Bending resistance of the spine at the scale of its nodes: a numerical regularisation
    of the midline (on in both profiles at c = 0.01, lampreyib.config.PROFILE_SPINE_BENDING_C;
    off in a configuration that does not set it).

    Why. The spine's links are stiff along their length but nothing in the spine itself
    resists a bend between two neighbouring links; the ties, cross links and diagonals hold
    it to the sides only through links that are nearly normal to it. When the muscles
    compress the body, the compressed spine on that elastic support is unstable at short
    wavelengths (its tangent stiffness has hundreds of negative modes at 1–4 % compression:
    ``dev/swimming/spine_buckling.py``). The immersed-boundary interpolation cannot move the
    nodes on scales below the grid's, so on the study's grid (9.4 spine nodes a cell) the spine
    stays smooth; on L/137 (4.7 a cell) it crumples at one to two cells (the book's
    *Energetics* chapter).

    What. With the spine nodes X_j, j = 0 … 2n, a node spacing ℓ = Δs/2, and a bending
    rigidity B_j = c E w_eff(s_j)³/12 (c times the body's target flexural rigidity, with the
    width floor of :func:`build_body`), the energy (per unit depth)

        E = Σ_{j=1}^{2n−1} (B_j / (2 ℓ³)) |X_{j+1} − 2 X_j + X_{j−1}|²

    is the discrete form of ∫ B κ²/2 ds for a straight rest shape. It is quadratic in X, so
    its force F = −A X (A = Dᵀ diag(B/ℓ³) D, D the second difference along the spine) is
    linear, and it is invariant under translation and rotation: the body stays a free swimmer
    (zero net force and torque). On the spine compressed by a strain ε with the body's supports
    it removes every negative mode once c exceeds about 2–3 ε² (the same script), and at the
    body's own wavelengths it adds c to the passive body's flexural rigidity over its target
    (c = 0.01: 1 %).

    c : the dimensionless strength (``numerics.spine_bending_c``); 0 turns it off.
    """

    def __init__(self, body, c):
        self.c = _strength("spine bending", c)
        cfg = body.config
        self.nodes = np.asarray(body.midline)
        # the spine's nodes are numbered in a row in build_body: a slice reads and writes them
        # without copying through the index array (the same arithmetic, a third of the time)
        n0 = int(self.nodes[0])
        self._sel = slice(n0, n0 + self.nodes.size) if np.array_equal(
            self.nodes, np.arange(n0, n0 + self.nodes.size)) else self.nodes
        self.ell = 0.5 * body.ds
        w = np.maximum(body.w_mid, cfg.width_floor * body.w_max)
        self.B = self.c * cfg.E * w ** 3 / 12.0
        self._k = self.B[1:-1] / self.ell ** 3
        self._n_nodes = body.structure.n_nodes

    def add_forces(self, X, F):
        """Add the bending force on the spine nodes to the (N, 2) force array F, in place."""
        if self.c != 0.0:
            # −Dᵀ diag(B/ℓ³) D X from differences of neighbours (A X would cancel the positions)
            Xm = X[self._sel]
            q = self._k[:, None] * (Xm[2:] - 2.0 * Xm[1:-1] + Xm[:-2])
            Fm = np.zeros_like(Xm)
            Fm[:-2] -= q
            Fm[1:-1] += 2.0 * q
            Fm[2:] -= q
            F[self._sel] += Fm
        return F

    def energy(self, X):
        """E [erg/cm] of the positions X."""
        if self.c == 0.0:
            return 0.0
        Xm = X[self._sel]
        d2 = Xm[2:] - 2.0 * Xm[1:-1] + Xm[:-2]   # not Xᵀ A X: that cancels the large positions
        return float(0.5 * np.sum(self._k * np.sum(d2 * d2, axis=1)))

    def stiffness_matrix(self):
        """(2N × 2N) sparse 𝒦 = −∂F/∂X of the bending force, unknowns ordered as X.ravel():
        A = Dᵀ diag(B/ℓ³) D on the spine nodes' coordinates, D the second difference."""
        from scipy.sparse import coo_matrix, diags, identity, kron

        nm = self.nodes.size
        D = diags([np.ones(nm - 2), -2.0 * np.ones(nm - 2), np.ones(nm - 2)], [0, 1, 2], shape=(nm - 2, nm))
        A = (D.T @ diags(self._k) @ D).tocoo()
        full = coo_matrix((A.data, (self.nodes[A.row], self.nodes[A.col])), shape=(self._n_nodes, self._n_nodes))
        return kron(full, identity(2), format="csr")


def cross_section_pairs(body):
    """(side, spine): every side node's index and that of the spine node of its cross-section
    (left and right node i sit beside spine node 2i), for
    :class:`lampreyib.ibsolver.WidthCoupling`."""
    side = np.concatenate([body.left, body.right])
    spine = np.concatenate([body.midline[::2], body.midline[::2]])
    if spine.size != side.size:
        raise LampreyError(f"the body's sides have {body.left.size} and {body.right.size} nodes; "
                           f"expected {body.midline[::2].size} each, one beside every other spine node")
    return side, spine


def filament_filter(body, sigma, ends="taper"):
    """The sparse (N × N) matrix W of a Gaussian smoothing along each of the body's three
    filaments (spine, left side, right side), for ``IBIntegrator(node_filter=W)``; ``sigma``:
    the standard deviation in cm of arclength (the swimmer's ``numerics.filament_smooth_h``
    times h). None if sigma is 0.

    W_ij = g_j(s_i − s_j) / Σ_k g_j(s_k − s_j) for nodes i, j of one filament (s the rest
    arclength; g_j a Gaussian of standard deviation σ_j = min(σ, d_j/4), d_j node j's distance
    to the nearer end of its filament, cut at 4σ_j): every column sums to one, so the force of
    node j reaches the grid spread over its neighbours without changing its sum, and the net
    force of the body on the fluid is that of its nodes; and since the nodes move with Wᵀ J u, a
    uniform flow carries every node with it. Each column is symmetric about its node, so node
    j's velocity is a symmetric mean of its neighbours' and a velocity varying linearly along
    the filament is kept; near an end the smoothing narrows, to none at the end node itself.
    (Rows near an end do not sum to one: a force uniform along the filament reaches the grid
    less uniformly there.) ``ends="cut"`` keeps σ_j = σ up to the ends instead (a column near
    an end is then the Gaussian cut there and normalised again, one-sided: the first version of
    this filter, kept for the comparison in ``dev/swimming/filament_ends.py``).

    W alone would change the torque on the fluid, to Σ (Wᵀ X)_j × F_j, by Σ (Wᵀ X − X)_j × F_j
    (of the order of σ² times the curvature, and at cut ends of the end forces times about
    0.8 σ); :class:`lampreyib.ibsolver.NodeFilter` adds the rank-one term that keeps it, and
    the swimmer uses that."""
    from scipy.sparse import coo_matrix

    sigma = float(sigma)
    if not (sigma >= 0 and np.isfinite(sigma)):
        raise LampreyError(f"the filament smoothing must be ≥ 0 and finite, got {sigma!r}")
    if ends not in ("taper", "cut"):
        raise LampreyError(f"filament_filter: ends must be 'taper' or 'cut', got {ends!r}")
    n = body.structure.n_nodes
    if sigma == 0.0:
        return None
    rows, cols, vals = [], [], []
    for idx in (body.midline, body.left, body.right):
        idx = np.asarray(idx)
        X = body.structure.X[idx]
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))]
        sig_j = (np.minimum(sigma, 0.25 * np.minimum(s, s[-1] - s)) if ends == "taper"   # narrower towards the ends
                 else np.full(s.size, sigma))
        d = s[:, None] - s[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.exp(-0.5 * (d / sig_j[None, :]) ** 2)
        g[np.abs(d) > 4.0 * sig_j[None, :] * (1 + 1e-12)] = 0.0
        g[np.arange(s.size), np.arange(s.size)] = 1.0                 # the end nodes (σ_j = 0): g = δ
        g /= g.sum(axis=0, keepdims=True)
        i, j = np.nonzero(g)
        rows.append(idx[i]); cols.append(idx[j]); vals.append(g[i, j])
    covered = np.zeros(n, bool)
    for idx in (body.midline, body.left, body.right):
        covered[np.asarray(idx)] = True
    rest = np.flatnonzero(~covered)   # nodes of no filament (none in build_body's body): W = 1 there
    rows.append(rest); cols.append(rest); vals.append(np.ones(rest.size))
    return coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()

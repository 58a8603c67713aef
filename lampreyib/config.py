"""The swimmer's configuration: every parameter of a run, as nested dataclasses that are
written to (and read back from) JSON, so a run directory stores exactly what produced it.

Write the default of a profile with ``lampreyib config --profile paper > my.json``, edit it, and
pass it back with ``lampreyib run CODE --config my.json``. Profiles:

quick   a coarse grid (h = 7.5 L/192) and 3 s simulated: for CI and for trying things
paper   the paper's domain (7.5 L × 3 L) at its finest spacing h = 7.5 L/512, 10 s simulated
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .codes import parse_code
from .errors import LampreyError


@dataclass
class FluidConfig:
    """Fluid domain and properties (CGS). The domain is periodic; its size is in body lengths."""
    Lx_L: float = 7.5            #: domain length in x, in body lengths (paper: 7.5 L)
    Ly_L: float = 3.0            #: domain height in y, in body lengths (paper: 3 L)
    nx: int = 512                #: cells in x (paper's finest level: 512)
    rho: float = 1.0             #: density, g/cm³
    mu: float = 0.01             #: dynamic viscosity, g/(cm s) (1 mPa s)
    kernel: str = "peskin4"      #: regularized delta
    #: FFT library of the fluid step: 'fftw' (FFTW via pyFFTW, ~1.5× faster transforms here) or
    #: 'scipy' (scipy.fft). They agree to round-off; the runs stored before this setting existed
    #: used 'scipy'.
    fft: str = "fftw"
    head_x_L: float = 6.0        #: head position, body lengths from the left edge (swims towards −x)
    #: κ of the advection scheme (lampreyib.fluid.FluidSolver): 1/3 third-order upwind-biased
    #: (the default, every stored run), 1 centred (no damping of the grid scale: at the paper's
    #: spacing it fills the swimmer's wake with grid-scale noise, see the book's Body chapter),
    #: −1 second-order upwind; −1 ≤ κ ≤ 1. Written
    #: to a configuration only when set away from 1/3, so that the configurations (and their
    #: hashes) of runs stored before this setting existed are unchanged.
    kappa: float = field(default=1.0 / 3.0, metadata={"omit_default": True})


@dataclass
class ActivationConfig:
    """The imposed neural wave (MODEL.md §2)."""
    period: float = 1.0          #: s
    duty: float = 0.36           #: fraction of the period each muscle is stimulated
    v_act_Ls: float = 0.93       #: speed of the wave head → tail, body lengths per second
    Fmax: float | None = None    #: muscle force scale, dyn/cm (F = Fmax·taper·Pc); None: the body's calibrated default (activation.default_fmax)
    ramp_cycles: float = 0.0     #: 0: full force from t = 0


@dataclass
class NumericsConfig:
    dt: float = 1.0e-4           #: time step, s (checked against the stiff-link limit at start)
    max_strain: float = 0.5      #: stop if a link's strain exceeds this
    max_cfl: float = 1.0         #: stop if the advective CFL number exceeds this
    #: time constant (s) of a first-order low-pass filter on the length rate the muscles see
    #: (0: none). The force-velocity factor α(vc) makes each muscle a damper acting explicitly on
    #: the IB nodes; unfiltered it sets off a grid-scale oscillation (see the book).
    muscle_rate_filter_s: float = 0.01
    #: stiffness-proportional (Rayleigh) damping of every link, β in s: a tension β·K·dL/dt
    #: along each link (0: none). Equal and opposite on the two end nodes, so the body stays a
    #: free swimmer. It damps the stiff grid-scale modes of the explicit IB scheme (damping
    #: ratio β·ω/2 at angular frequency ω) and leaves the 1-Hz body wave alone.
    link_damping_s: float = 0.0
    #: standard deviation, in grid spacings h, of a Gaussian smoothing along each side of the
    #: length rate the muscles see (0: none). A muscle link is a fifth of a cell long; the
    #: force-velocity factor α(vc) couples rate differences between neighbouring links, which
    #: the grid cannot resolve, and explicitly that coupling is unstable at the grid scale.
    #: σ = h removes wavelengths of 2h (factor 0.007) and keeps the body wave (0.99 at 0.8 L).
    muscle_rate_smooth_h: float = 1.0
    #: strength c of a penalty on strain differences between neighbouring lateral links
    #: (lampreyib.body.SpacingRegulariser; 0: none, the study's runs). It resists the
    #: link-by-link alternation of lengths that builds up with the grid's period in the
    #: shortened, active parts of the sides, with c times the collagen's stiffness, and leaves
    #: uniform and smoothly varying strains alone.
    lateral_spacing_c: float = 0.0
    #: strength c of a bending resistance of the spine at the scale of its nodes
    #: (lampreyib.body.SpineBending; 0: none, the study's earlier runs; both profiles set
    #: PROFILE_SPINE_BENDING_C): a rigidity of c times the body's target E w³/12 on the midline.
    #: Without it the muscles' compression buckles the spine below the grid scale, within a
    #: second on L/137 and within the 10 s on the study's L/68. Left out of the written
    #: configuration at 0, so configurations (and hashes) of runs made before it are unchanged.
    spine_bending_c: float = field(default=0.0, metadata={"omit_default": True})
    #: standard deviation, in grid spacings h, of a Gaussian smoothing along each filament
    #: between the nodes and the delta function (lampreyib.body.filament_filter; 0: none, every
    #: run before it). The grid receives the smoothed nodal forces and the nodes move with the
    #: same smoothing of the interpolated velocity, so the power into the fluid is unchanged in
    #: form and the net force exactly. The spine has 4.7 (L/137) to 9.4 (L/68) nodes a cell:
    #: node-to-node force differences that the grid cannot resolve otherwise leak into flow at
    #: the grid's scale. At 0.5 on L/68 that flow falls about fivefold, but the swimmer does not
    #: swim faster (the book's Results, "The nodes' forces smoothed along the body"). Left out of
    #: the written configuration at 0.
    filament_smooth_h: float = field(default=0.0, metadata={"omit_default": True})
    #: the fraction c of the body's width at which the fluid sees it (lampreyib.ibsolver.
    #: WidthCoupling; 1: the body as it is, every run before it). Each side node is spread and
    #: interpolated at c of its distance from its spine node, with the forces and velocities
    #: mapped so that the net force, torque, each cross-section's force moment and the power
    #: into the fluid are the nodes' own. The links and muscles act at the true positions. On
    #: the study's L/68 the width is 0.5-5.4 h, and the prescribed paper wave swims at a third of
    #: its speed as a line (dev/swimming/README.md, twenty-third round). Left out of the written
    #: configuration at 1. At 0 the fluid sees the spine alone: each side node moves with its
    #: spine node and the spine's local rotation, and its force and moment reach the fluid as a
    #: force and a couple on the spine (lampreyib.ibsolver.SectionCoupling); its stiff-link limit
    #: on L/68 is 8.5e-5 s, and there the paper profile's runs went numerically unstable within
    #: 4 s, with or without velocity dependence (twenty-third round): not for use yet.
    coupling_width: float = field(default=1.0, metadata={"omit_default": True})
    #: amplitude, in grid spacings h, of a random displacement of every node at t = 0 (each
    #: coordinate a Gaussian of this standard deviation; 0: none, every run before it). For
    #: ensembles: the coupled runs are chaotic, so a change in the last bits (another FFT library,
    #: another CPU) grows to the size of the motion within the 10 s, and one run is one sample.
    #: Members that differ only in `perturb_seed`, at an amplitude far below anything physical
    #: (1e-9 h), sample that spread on purpose. Left out of the written configuration at 0.
    perturb_nodes_h: float = field(default=0.0, metadata={"omit_default": True})
    #: the seed of that displacement (numpy's default_rng); used only where perturb_nodes_h > 0.
    #: Left out of the written configuration at 0.
    perturb_seed: int = field(default=0, metadata={"omit_default": True})
    #: the coupled time step (lampreyib.ibsolver.IBIntegrator): 'explicit' (the structure's
    #: forces at the predictor, every run before it; dt below the stiff-link limit) or 'implicit'
    #: (lampreyib.implicit: the links' stiffness and the muscles' rate and length dependence
    #: linearised about the predictor and solved with the fluid by GMRES; dt is not held to the
    #: stiff-link limit, and the muscles need no rate filter, muscle_rate_filter_s = 0). Left
    #: out of the written configuration at 'explicit'.
    scheme: str = field(default="explicit", metadata={"omit_default": True})


@dataclass
class OutputConfig:
    nodes_hz: float = 50.0       #: node positions and velocities
    muscle_hz: float = 100.0     #: per-segment muscle state
    vorticity_hz: float = 20.0   #: vorticity fields (for the videos)
    energy_hz: float = 100.0     #: cumulative work, energies, centre of mass
    checkpoint_s: float = 0.5    #: simulated seconds between checkpoints


@dataclass
class SwimmerConfig:
    code: str = "VLWσ"
    profile: str = "paper"
    t_end: float = 10.0
    body: dict = field(default_factory=dict)        #: overrides of lampreyib.body.BodyConfig fields
    muscle: dict = field(default_factory=dict)      #: overrides of lampreyib.muscle.TABLE1 fields
    activation: ActivationConfig = field(default_factory=ActivationConfig)
    fluid: FluidConfig = field(default_factory=FluidConfig)
    numerics: NumericsConfig = field(default_factory=NumericsConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        for sec in ("activation", "fluid", "numerics", "output"):
            for f in dataclasses.fields(getattr(self, sec)):
                if f.metadata.get("omit_default") and d[sec][f.name] == f.default:
                    del d[sec][f.name]
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1, ensure_ascii=False)

    @classmethod
    def from_dict(cls, d: dict) -> "SwimmerConfig":
        if not isinstance(d, dict):
            raise LampreyError("a swimmer configuration must be a JSON object")
        kw = {}
        sub = {"activation": ActivationConfig, "fluid": FluidConfig, "numerics": NumericsConfig,
               "output": OutputConfig}
        names = {f.name for f in dataclasses.fields(cls)}
        for k, v in d.items():
            if k not in names:
                raise LampreyError(f"unknown configuration key {k!r} (known: {', '.join(sorted(names))})")
            if k in sub:
                if not isinstance(v, dict):
                    raise LampreyError(f"configuration section {k!r} must be an object")
                fn = {f.name for f in dataclasses.fields(sub[k])}
                bad = [x for x in v if x not in fn]
                if bad:
                    raise LampreyError(f"unknown key(s) {', '.join(bad)} in section {k!r} (known: {', '.join(sorted(fn))})")
                kw[k] = sub[k](**v)
            else:
                kw[k] = v
        cfg = cls(**kw)
        cfg.validate()
        return cfg

    @classmethod
    def load(cls, path) -> "SwimmerConfig":
        p = Path(path)
        if p.is_dir():
            raise LampreyError(f"configuration {p} is a folder, not a file (write one with `lampreyib config`)")
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise LampreyError(f"configuration file {p} not found") from None
        except UnicodeDecodeError as exc:
            raise LampreyError(f"configuration {p} is not UTF-8 text (byte {exc.start}); write it with "
                               f"`lampreyib config` and edit it as text") from None
        except (OSError, json.JSONDecodeError) as exc:
            raise LampreyError(f"cannot read configuration {p}: {exc}") from None
        return cls.from_dict(d)

    def validate(self):
        if not isinstance(self.code, str):
            raise LampreyError(f"configuration code = {self.code!r}; expected a swimmer code such as 'VLWσ'")
        c = parse_code(self.code)
        self.code = c.name
        if self.profile not in ("quick", "paper"):   # the profiles of profile()
            raise LampreyError(f"configuration profile = {self.profile!r}; expected 'quick' or 'paper'")
        for sec in ("body", "muscle"):
            if not isinstance(getattr(self, sec), dict):
                raise LampreyError(f"configuration section {sec!r} = {getattr(self, sec)!r}; expected an object "
                                   f"({{name: value}} overrides, or {{}})")
        for name in ("kernel", "fft"):
            if not isinstance(getattr(self.fluid, name), str):
                raise LampreyError(f"configuration fluid.{name} = {getattr(self.fluid, name)!r}; expected a name")
        def num(section, name, v, lo=0.0, strict=True):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or \
                    (v <= lo if strict else v < lo):
                where = f"{section}.{name}" if section else name
                raise LampreyError(f"configuration {where} = {v!r}; expected a finite number "
                                   f"{'>' if strict else '>='} {lo:g}")
        num("", "t_end", self.t_end)
        for sec in ("activation", "fluid", "numerics", "output"):
            obj = getattr(self, sec)
            for f in dataclasses.fields(obj):
                v = getattr(obj, f.name)
                if f.name in ("kernel", "fft", "kappa", "scheme") or (f.name == "Fmax" and v is None):
                    continue
                num(sec, f.name, v, strict=f.name not in ("ramp_cycles", "head_x_L", "muscle_rate_filter_s", "link_damping_s", "muscle_rate_smooth_h",
                                                                    "lateral_spacing_c", "spine_bending_c", "filament_smooth_h",
                                                                    "perturb_nodes_h", "perturb_seed", "coupling_width"))
        cw = self.numerics.coupling_width
        if not (0.0 <= cw <= 1.0):
            raise LampreyError(f"configuration numerics.coupling_width = {cw!r}; expected a number in [0, 1] "
                               f"(1: the body as it is; 0: the spine alone, with rigid sections)")
        if cw != 1.0 and self.numerics.filament_smooth_h > 0:
            raise LampreyError("configuration: numerics.coupling_width and numerics.filament_smooth_h cannot "
                               "both be set")
        from .implicit import SCHEMES
        if self.numerics.scheme not in SCHEMES:
            raise LampreyError(f"configuration numerics.scheme = {self.numerics.scheme!r}; expected one of "
                               f"{', '.join(map(repr, SCHEMES))}")
        ps = self.numerics.perturb_seed
        if isinstance(ps, bool) or not isinstance(ps, int) or not (0 <= ps < 2 ** 63):
            raise LampreyError(f"configuration numerics.perturb_seed = {ps!r}; expected an integer in [0, 2^63)")
        if not (0 < self.activation.duty < 1):
            raise LampreyError(f"configuration activation.duty = {self.activation.duty}; expected 0 < duty < 1")
        from .fluid import FFT_BACKENDS, fftw_available
        if self.fluid.fft not in FFT_BACKENDS:
            raise LampreyError(f"configuration fluid.fft = {self.fluid.fft!r}; expected one of "
                               f"{', '.join(map(repr, FFT_BACKENDS))}")
        if self.fluid.fft == "fftw":
            if not fftw_available():
                raise LampreyError("configuration fluid.fft = 'fftw' needs pyFFTW (pip install pyfftw); "
                                   "or set fluid.fft to 'scipy'")
        k = self.fluid.kappa
        if isinstance(k, bool) or not isinstance(k, (int, float)) or not (-1.0 <= k <= 1.0):
            raise LampreyError(f"configuration fluid.kappa = {k!r}; expected a number in [-1, 1] (1/3: the default)")
        hx = self.fluid.head_x_L
        if not hx < self.fluid.Lx_L:   # (≥ 0 and finite: checked above)
            raise LampreyError(f"configuration fluid.head_x_L = {hx!r}; expected a position in the domain, "
                               f"0 ≤ head_x_L < Lx_L = {self.fluid.Lx_L:g}")
        if int(self.fluid.nx) != self.fluid.nx or self.fluid.nx < 16:
            raise LampreyError(f"configuration fluid.nx = {self.fluid.nx}; expected an integer ≥ 16")
        from .muscle import TABLE1
        TABLE1.replace(**self.muscle)  # validates names and values
        return self


#: Both profiles give the spine its node-scale bending (lampreyib.body.SpineBending) at 1% of the
#: body's target rigidity: without it the muscles' compression buckles the spine of the discrete
#: body (the Energetics chapter, "The spine's crumple"). The dataclass default stays 0, so a stored
#: configuration that lacks the entry (every run made before it existed) still reads as none.
PROFILE_SPINE_BENDING_C = 0.01
#: The codes without length dependence shorten some lateral links by more than half; the study
#: runs to 0.9 (still stopping a run whose links collapse or tear).
PROFILE_MAX_STRAIN = 0.9


#: Each profile's body, named in every configuration it writes. The paper profile has the authors'
#: thin body (lampreyib.body.THIN). The quick profile's grid (h = L/26) is coarser than that body is
#: wide (0.6 of a cell): on it the thin body bends but carries no travelling wave to measure, so the
#: quick profile keeps the wide body (``"wide"``), as a cheap swimmer for drawing every figure. The
#: runs stored before the thin body have no width_profile in their configuration: their body is the
#: wide one, as their stored metadata (w_max, perimeter, mass) say.
PROFILE_BODY = {"paper": {"width_profile": "thin"}, "quick": {"width_profile": "wide"}}


def profile(name: str, code: str = "VLWσ") -> SwimmerConfig:
    """The default configuration of a profile ('quick' or 'paper'): the dataclass defaults with
    the node-scale spine bending on (PROFILE_SPINE_BENDING_C) and the strain limit at
    PROFILE_MAX_STRAIN; quick also has a coarse grid, a longer step, 3 s and the wide body. Both
    name their body (PROFILE_BODY), so that a configuration they write says which body it is."""
    if name == "paper":
        cfg = SwimmerConfig(code=code, profile="paper", t_end=10.0, body=dict(PROFILE_BODY["paper"]),
                            numerics=NumericsConfig(max_strain=PROFILE_MAX_STRAIN, spine_bending_c=PROFILE_SPINE_BENDING_C))
    elif name == "quick":
        cfg = SwimmerConfig(code=code, profile="quick", t_end=3.0, body=dict(PROFILE_BODY["quick"]),
                            fluid=FluidConfig(nx=192),
                            numerics=NumericsConfig(dt=2.5e-4, max_strain=PROFILE_MAX_STRAIN,
                                                    spine_bending_c=PROFILE_SPINE_BENDING_C),
                            output=OutputConfig(nodes_hz=40.0, vorticity_hz=20.0, checkpoint_s=0.5))
    else:
        raise LampreyError(f"unknown profile {name!r}: use 'quick' or 'paper'")
    return cfg.validate()

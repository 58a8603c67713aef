"""The 24 swimmer codes of the paper (Fig. 6) and the switches they stand for.

A code has four characters: ``V``/``0`` velocity dependence α(vc), ``L``/``0`` length
dependence λ(lc), ``W``/``0`` work-dependent deactivation m, and ``S``/``σ``/``0`` the series
spring: stiff (μ = μ0 + μ1), calcium-dependent (μ = μ0 + μ1·Caf) or soft (μ = μ0).
``s`` or ``sigma`` are accepted for σ; the canonical spelling uses ``σ`` and the file-system
spelling uses ``s`` (``VLWs``).
"""
from dataclasses import dataclass
from itertools import product

from .errors import LampreyError

SPRING_SOFT, SPRING_SIGMA, SPRING_STIFF = 0, 1, 2
_SPRING_CHARS = {"0": SPRING_SOFT, "σ": SPRING_SIGMA, "S": SPRING_STIFF}
_SPRING_NAMES = {SPRING_SOFT: "soft", SPRING_SIGMA: "calcium-dependent", SPRING_STIFF: "stiff"}


@dataclass(frozen=True)
class Code:
    """A parsed swimmer code."""

    V: bool
    L: bool
    W: bool
    spring: int  # SPRING_SOFT, SPRING_SIGMA or SPRING_STIFF

    @property
    def flags(self) -> int:
        """Bit field for the muscle kernel: 1 = V, 2 = L, 4 = W."""
        return (1 if self.V else 0) | (2 if self.L else 0) | (4 if self.W else 0)

    @property
    def name(self) -> str:
        """Canonical spelling, e.g. ``VLWσ``."""
        sp = {v: k for k, v in _SPRING_CHARS.items()}[self.spring]
        return ("V" if self.V else "0") + ("L" if self.L else "0") + ("W" if self.W else "0") + sp

    @property
    def path_name(self) -> str:
        """Spelling for file names: σ written as ``s`` (``VLWs``)."""
        return self.name.replace("σ", "s")

    def describe(self) -> str:
        on = lambda b: "on" if b else "off"  # noqa: E731
        return (f"{self.name}: velocity dependence {on(self.V)}, length dependence {on(self.L)}, "
                f"work-dependent deactivation {on(self.W)}, {_SPRING_NAMES[self.spring]} series spring")

    def __str__(self):
        return self.name


def parse_code(code) -> Code:
    """Parse a swimmer code such as ``"VLWσ"``, ``"VLWs"``, ``"VLWsigma"`` or ``"000S"``.

    Raises LampreyError naming the offending character for anything else.
    """
    if isinstance(code, Code):
        return code
    if not isinstance(code, str):
        raise LampreyError(f"swimmer code must be a string like 'VLWσ', got {type(code).__name__}")
    raw = code.strip()
    s = raw
    if s.endswith("sigma"):
        s = s[: -len("sigma")] + "σ"
    if len(s) == 4 and s[3] == "s":
        s = s[:3] + "σ"
    for pos, (ch, allowed, what) in enumerate(zip(
            s, ("V0", "L0", "W0", "Sσ0"),
            ("velocity dependence (V or 0)", "length dependence (L or 0)",
             "work-dependent deactivation (W or 0)", "series spring (S, σ/s or 0)"))):
        if ch not in allowed:
            raise LampreyError(f"unknown swimmer code {raw!r}: character {pos + 1} is {ch!r}, "
                               f"expected {what}")
    if len(s) != 4:
        raise LampreyError(f"unknown swimmer code {raw!r}: expected 4 characters like 'VLWσ' or '000S'")
    return Code(V=s[0] == "V", L=s[1] == "L", W=s[2] == "W", spring=_SPRING_CHARS[s[3]])


def all_codes():
    """The 24 codes in the order of the paper's code grid (Fig. 6 / Fig. 10)."""
    return [parse_code(v + l + w + sp) for sp in "Sσ0" for w in "0W" for v in "0V" for l in "0L"]


ALL = tuple(c.name for c in all_codes())
assert len(set(ALL)) == 24 and set(ALL) == {v + l + w + s for v, l, w, s in product("0V", "0L", "0W", "Sσ0")}

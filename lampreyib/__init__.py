"""lampreyib: the coupled muscle-body-fluid lamprey swimmer of Hamlet, Fauci & Tytell (2015).

Modules
-------
muscle      the single-segment muscle model (paper §2.1, Eqs. 1-13): TABLE1, drive, work_loop, fit
codes       the 24 swimmer codes (V/0, L/0, W/0, S/σ/0) and their switches
"""
__version__ = "0.1.0"

from .errors import LampreyError  # noqa: F401

"""lampreyib: the coupled muscle-body-fluid lamprey swimmer of Hamlet, Fauci & Tytell (2015).

Physics
    muscle       the single-segment muscle model (§2.1, Eqs. 1-13): TABLE1, drive, work_loop, fit
    codes        the 24 swimmer codes (V/0, L/0, W/0, S/σ/0) and their switches
    body         the three-filament body (§2.2, Fig. 5), its calibration by a bending test
    activation   the neural wave and the muscle forces on the body
    fluid        periodic MAC Navier–Stokes (§2.3)
    ib           regularized delta functions: spreading and interpolation
    structure    nodes, linear and tension-only links, target points
    ibsolver     the coupled immersed-boundary step, its stability limit, blow-up detection
    swimmer      body + muscles + fluid
Running and analysis
    config       every parameter of a run (JSON);  simulation  the run loop, checkpoints, resume
    store        the HDF5 run format;  sweep  many runs as jobs (local processes or Dask)
    energetics, kinematics, analysis   §2.4 and §2.5 on stored runs
    validate, bench                    solver validation cases and benchmarks
"""
__version__ = "0.1.0"

from .errors import LampreyError  # noqa: F401

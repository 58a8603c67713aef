"""How the first releases' body-wave estimator (kinematics.body_wave(method="lag")) depends on
its lag and on the midline's sampling; figures/_wave.py compares it with the crest tracker that
replaced it.

usage: python dev/swimming/wave_lag.py RUN [RUN ...]

For each run (a full run directory or a compact one): the wavelength and the wave speed of
lampreyib.kinematics.body_wave(method="lag", min_rel=0.2) (the first releases' estimator) over
6–10 s with lag_s = 0.02, 0.05, 0.1 (its default) and 0.2 s, the phase lag 1 − c/V_act that the wave speed gives, and f·λ, which a steady
travelling wave's speed equals."""
import sys

from lampreyib import kinematics as K
from lampreyib.store import Run

for d in sys.argv[1:]:
    r = Run(d)
    nodes, st, L = r["nodes"], r["static"], r.metadata["length"]
    t, Xm = nodes["t"], nodes["X"][:, st["midline"], :]
    f = 1.0 / r.config["activation"]["period"]
    v_act = r.config["activation"]["v_act_Ls"]
    print(f"{d}: {t.size} frames, {Xm.shape[1]} midline nodes")
    for lag in (0.02, 0.05, 0.1, 0.2):
        lam, c = K.body_wave(t, Xm, L, 6.0, 10.0, method="lag", lag_s=lag, min_rel=0.2)
        print(f"  lag_s {lag:4g} s: wavelength {lam / L:.3f} L (f·λ {f * lam / L:.3f} L/s), wave speed {c / L:.3f} L/s, "
              f"phase lag {1 - c / L / v_act:.3f}")

"""Fig. 4: the single-segment model against the measured work loops, ten stimulus phases.

Force traces (model black, data blue dotted) over one 1-s cycle, the imposed length below
each, stimulus shaded; and a summary of peak force, net work and RMS error per phase.
The model runs the Fig. 4 protocol (forward Euler, dt = 2.5e-5 s) in about 0.05 s.
The figure is drawn by :mod:`lampreyib.plots_muscle`; this script is its command line.
"""
import _common
from lampreyib.plots_muscle import make_figure, summary_figure  # noqa: F401

if __name__ == "__main__":
    _common.cli(make_figure, "fig04_workloops", __doc__)

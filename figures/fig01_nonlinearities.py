"""Fig. 1: the four nonlinearities of the muscle model, each with its 'off' value.

(A) force-length λ(lc), Eqs. 4, 6; (B) force-velocity α(vc), Eqs. 5, 7; (C) work-dependent
deactivation: m(t) during a work loop (top) and its effect on Caf (bottom), Eqs. 11-13;
(D) series stiffness μ(Caf), Eq. 3, with the stiff (S) and soft (0) constants.
Computed from the model with the Table 1 parameters (a fraction of a second).
"""
import numpy as np

import _common
from _common import MODEL, OFF, OFF2, plt
from lampreyib import muscle as m


def make_figure(params=None, phase=0.0):
    p = params or m.TABLE1
    fig = plt.figure(figsize=(10, 6.4), constrained_layout=True)
    gs = fig.add_gridspec(2, 3, width_ratios=[1, 1, 1])
    axA = fig.add_subplot(gs[0, 0])
    lc = np.linspace(0.6, 1.2, 400)
    axA.plot(lc, m.lam_of(lc, p), color=MODEL, label="L: $\\lambda(l_c)$")
    axA.axhline(1.0, color=OFF, label="0: $\\lambda = 1$")
    axA.axvline(p.lc0, color="0.6", ls=":", lw=1)
    axA.set(xlabel="$l_c$ ($L_0$)", ylabel="$\\lambda$", title="A  force–length (Eqs. 4, 6)", ylim=(-0.05, 1.15))
    axA.legend(loc="lower center", fontsize=8)

    axB = fig.add_subplot(gs[1, 0])
    vc = np.linspace(-1.5, 0.5, 400)
    axB.plot(vc, m.alpha_of(vc, p), color=MODEL, label="V: $\\alpha(v_c)$")
    axB.axhline(1.0, color=OFF, label="0: $\\alpha = 1$")
    axB.axvline(0, color="0.6", ls=":", lw=1)
    axB.set(xlabel="$v_c$ ($L_0$/s; < 0 shortening)", ylabel="$\\alpha$", title="B  force–velocity (Eqs. 5, 7)")
    axB.legend(loc="upper left", fontsize=8)

    on = m.work_loop(phase, "VLWσ", p, dt=2.5e-5)
    off = m.work_loop(phase, "VL0σ", p, dt=2.5e-5)
    axC1 = fig.add_subplot(gs[0, 1])
    axC1.plot(on.t, on.m, color=MODEL, label="W: $m(t)$")
    axC1.plot(off.t, off.m, color=OFF, label="0: $m = 1$")
    axC1.axvspan(0, m.DUTY, color="0.92", zorder=0)
    axC1.set(ylabel="$m$", title=f"C  work-dependent deactivation (φ = {phase:g})")
    axC1.legend(fontsize=8)
    axC2 = fig.add_subplot(gs[1, 1], sharex=axC1)
    axC2.plot(on.t, on.Caf, color=MODEL, label="W on")
    axC2.plot(off.t, off.Caf, color=OFF, label="W off")
    axC2.axvspan(0, m.DUTY, color="0.92", zorder=0)
    axC2.set(xlabel="t (s); grey: stimulus on", ylabel="$Ca_f$")
    axC2.legend(fontsize=8)

    axD = fig.add_subplot(gs[:, 2])
    caf = np.linspace(0, 1, 200)
    axD.plot(caf, m.mu_of(caf, 1, p), color=MODEL, label="σ: $\\mu_0 + \\mu_1 Ca_f$")
    axD.plot(caf, m.mu_of(caf, 2, p), color=OFF, label="S: $\\mu_0 + \\mu_1$ (stiff)")
    axD.plot(caf, m.mu_of(caf, 0, p), color=OFF2, label="0: $\\mu_0$ (soft)")
    axD.set(xlabel="$Ca_f$", ylabel="$\\mu$ (P0/L0)", title="D  series stiffness (Eq. 3)")
    axD.legend(fontsize=8)
    return fig


if __name__ == "__main__":
    _common.cli(make_figure, "fig01_nonlinearities", __doc__)

"""Where an unstable run's muscles absorb energy, by frequency.

usage: python dev/swimming/khz.py RUN [STEPS]

Restarts the swimmer of RUN from its final state (RUN/final_state.npz), advances it STEPS steps
(default 2500) and records every step's muscle force F, raw link rate dL/dt, the filtered rate
the muscles see and the link length. Prints the total mean muscle power, the segments that
absorb most, and for the worst segment the cross-spectrum −Re(F̂ conj(V̂)) summed in frequency
bands (where the power goes), the dominant frequency of F, and a least-squares split of F's
800–4000 Hz part into a term proportional to the link length (the length dependence) and one
proportional to the filtered rate (the force–velocity factor).
"""
import json
import sys
import time

import numpy as np

from lampreyib.config import SwimmerConfig
from lampreyib.swimmer import Swimmer


def main():
    run = sys.argv[1]
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 2500
    cfg = SwimmerConfig.from_dict(json.load(open(f"{run}/config.json")))
    sw = Swimmer(cfg, check_dt=False)
    z = np.load(f"{run}/final_state.npz")
    sw.load_state({k[len("model__"):]: z[k] for k in z.files if k.startswith("model__")})
    F, V, Vm, L = [], [], [], []
    t0 = time.time()
    for _ in range(n):
        sw.step()
        F.append(sw.force.copy())
        V.append(sw.dLdt.copy())
        Vm.append(sw._Vm * sw.L0)
        L.append(sw._Lm.copy())
    F, V, Vm, L = map(np.array, (F, V, Vm, L))
    dt = sw.dt
    P = -(F * V)
    print(f"{n} steps from t = {sw.t - n * dt:.3f} s ({time.time() - t0:.0f} s wall); "
          f"total mean muscle power {P.sum(1).mean():.3g} erg/s")
    worst = np.argsort(P.mean(0))[:5]
    for i in worst:
        print(f"  segment at s = {sw.s_muscle[i] / sw.body.length:.3f} L, side {sw.side[i]}: mean power "
              f"{P[:, i].mean():.3g} erg/s, mean force {F[:, i].mean():.3g} dyn/cm")
    i = worst[0]
    f = np.fft.rfftfreq(n, dt)
    Fh, Vh = np.fft.rfft(F[:, i] - F[:, i].mean()), np.fft.rfft(V[:, i] - V[:, i].mean())
    cs = -(Fh * np.conj(Vh)).real * 2 / n ** 2
    for a, b in ((0, 20), (20, 100), (100, 500), (500, 1000), (1000, 3000), (3000, 0.5 / dt)):
        m = (f >= a) & (f < b)
        print(f"  {a:6.0f}–{b:6.0f} Hz: power {cs[m].sum():10.3g} erg/s")
    print(f"  dominant frequency of F: {f[5 + np.argmax(np.abs(Fh[5:]))]:.0f} Hz")

    def band(x, lo=800.0, hi=4000.0):
        X = np.fft.rfft(x - x.mean())
        X[(f < lo) | (f > hi)] = 0.0
        return np.fft.irfft(X, n)

    fb, lb, vb = band(F[:, i]), band(L[:, i]), band(Vm[:, i])
    A = np.vstack([lb, vb]).T
    coef = np.linalg.lstsq(A, fb, rcond=None)[0]
    expl = 1.0 - np.sum((A @ coef - fb) ** 2) / np.sum(fb ** 2)
    print(f"  800–4000 Hz part of F: rms {fb.std():.3g}; through the length {abs(coef[0]) * lb.std():.3g}, "
          f"through the filtered rate {abs(coef[1]) * vb.std():.3g} (the two explain {100 * expl:.0f} %)")


if __name__ == "__main__":
    main()

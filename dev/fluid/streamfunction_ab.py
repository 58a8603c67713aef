"""The fluid step's solve in streamfunction form (lampreyib.fluid.FluidSolver.end_step: the curl of
the right-hand side, one forward and one inverse FFT, the velocity from the streamfunction) against
the solve and projection of both velocity components that the step did before (two forward and two
inverse FFTs, then lampreyib._fluid.spectral_solve_cached, which the kernels still have), in one
process: two paper-profile `VLWσ` swimmers built alike, one of them with the old end_step, in
interleaved rounds of 50 steps. Prints the median and fastest round of each, their ratio, and how far
the two swimmers' velocities have drifted apart (round-off) after all the rounds.

Run: python dev/fluid/streamfunction_ab.py [ROUNDS] (one core; ~1 min at 16 rounds).
"""
import sys
import time
import types

import numpy as np

from lampreyib import fluid
from lampreyib.config import profile
from lampreyib.swimmer import Swimmer


def old_end_step(self):
    """FluidSolver.end_step as it was: both components through the FFTs, the cached solve."""
    dt = self._dt_pending
    g = self.grid
    uh, vh = self.fft.forward(self._ru, self._rv)
    if getattr(self, "_old_factors_dt", None) != dt:
        nk = g.nx // 2 + 1
        self._S = np.empty((g.ny, nk))
        self._Q = np.empty((g.ny, nk))
        fluid._fluid.spectral_factors(g.ax, g.ay, 1.0 / dt, 0.5 * self.nu, self._S, self._Q)
        self._S *= self.fft.scale
        self._Q *= self.fft.scale
        self._old_factors_dt = dt
    fluid._fluid.spectral_solve_cached(uh, vh, g.ax, g.ay, self._S, self._Q)
    self.u, self.v = self.fft.inverse(uh, vh)
    finite = np.isfinite(self.u[0].sum() + self.v[0].sum())
    self.dt_old = dt
    self._dt_pending = None
    self.t += dt
    self.nstep += 1
    return finite


def main(rounds=16, per_round=50, warm=100):
    cfg = profile("paper", "VLWσ")
    new = Swimmer(cfg)
    old = Swimmer(cfg, check_dt=False)
    old.ib.fluid.end_step = types.MethodType(old_end_step, old.ib.fluid)
    for sw in (new, old):
        for _ in range(warm):
            sw.step()
    times = {"streamfunction (main)": [], "both components (before)": []}
    for _ in range(rounds):
        for name, sw in (("streamfunction (main)", new), ("both components (before)", old)):
            t0 = time.perf_counter()
            for _ in range(per_round):
                sw.step()
            times[name].append(1e3 * (time.perf_counter() - t0) / per_round)
    for name, t in times.items():
        print(f"{name:26s} median {np.median(t):.3f} ms per step, fastest round {np.min(t):.3f} ms")
    a, b = times["streamfunction (main)"], times["both components (before)"]
    print(f"ratio new/old: median of the rounds {np.median(a) / np.median(b):.3f}, "
          f"per-round pairs {np.median(np.array(a) / np.array(b)):.3f}, fastest {np.min(a) / np.min(b):.3f}")
    fn, fo = new.ib.fluid, old.ib.fluid
    d = max(np.abs(fn.u - fo.u).max(), np.abs(fn.v - fo.v).max()) / max(np.abs(fo.u).max(), np.abs(fo.v).max())
    print(f"after {warm + rounds * per_round} steps the velocities differ by {d:.2e} of max|u| (round-off)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 16)

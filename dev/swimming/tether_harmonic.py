"""Tether the first 1-Hz harmonic of a recorded free swimmer's midline (relative to its centre
of mass; smooth, width fixed) and measure the mean force on the fluid (thrust).

usage: tether_harmonic.py RUN_DIR NX K_TARGET T0 T1
"""
import sys

import numpy as np
from scipy.fft import next_fast_len

from lampreyib.body import build_body, BodyConfig
from lampreyib.fluid import Grid, FluidSolver
from lampreyib.ibsolver import IBIntegrator, stiffness_dt_limit
from lampreyib.store import Run
from lampreyib.structure import Structure

run = Run(sys.argv[1]); nx = int(sys.argv[2]); Kt = float(sys.argv[3]); t_a, t_b = float(sys.argv[4]), float(sys.argv[5])
b = build_body(BodyConfig()); L = b.length; h = 7.5 * L / nx
g = Grid(nx, next_fast_len(int(round(3 * L / h)), real=True), h)
tn = run["nodes"]["t"]; mid = run["static"]["midline"]
com = run["energy"]["com"]; te = run["energy"]["t"]
sel = (tn >= t_a) & (tn < t_b)
Y = run["nodes"]["X"][sel][:, mid, 1] - np.interp(tn[sel], te, com[:, 1])[:, None]
tt = tn[sel]
Y0 = Y.mean(axis=0)
Y1 = 2 * np.mean((Y - Y0) * np.exp(-2j * np.pi * tt)[:, None], axis=0)
sm = b.s_mid
print("harmonic amplitude |Y1|/L at s/L = 0, .25, .5, .75, 1:", (2 * np.abs(Y1[::160]) / L).round(3))
side = np.zeros(b.structure.n_nodes); side[b.left] = 1; side[b.right] = -1
wnode = np.zeros(b.structure.n_nodes); wnode[b.left] = b.w_lat; wnode[b.right] = b.w_lat
s_node = b.s_node
x0, y0 = 3 * L, 0.5 * g.Ly


def pos(t):
    ramp = min(1.0, t / 0.5)
    yc_m = Y0 * 0 + ramp * np.real(Y1 * np.exp(2j * np.pi * t))
    yc = np.interp(s_node, sm, yc_m)
    slope = np.gradient(yc_m, sm)
    sl = np.interp(s_node, sm, slope)
    nrm = np.column_stack([-sl, np.ones_like(sl)]); nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    return np.column_stack([x0 + s_node, y0 + yc]) + (0.5 * wnode * side)[:, None] * nrm


X = pos(0.0)
st = Structure(X.copy()); st.add_targets(np.arange(st.n_nodes), Kt, X.copy())
dt = 0.5 * stiffness_dt_limit(g, st, X)[0]
ibi = IBIntegrator(FluidSolver(g), st, X=X)
fx, ts = [], []
for k in range(int((t_b - t_a) / dt)):
    st.set_target_positions(pos(ibi.t + 0.5 * dt)); ibi.step(dt)
    fx.append(ibi.F[:, 0].sum()); ts.append(ibi.t)
fx, ts = np.array(fx), np.array(ts)
for a in np.arange(0, t_b - t_a, 0.5):
    s_ = (ts >= a) & (ts < a + 0.5)
    print(f"t {a:.1f}: mean force on fluid x {fx[s_].mean():8.2f} dyn/cm", flush=True)

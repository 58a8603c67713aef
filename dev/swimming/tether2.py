"""Tether the free swimmer's own recorded kinematics (relative to its COM in x) and measure thrust."""
import numpy as np, sys, time
from lampreyib.fluid import Grid, FluidSolver
from lampreyib.ibsolver import IBIntegrator, stiffness_dt_limit
from lampreyib.structure import Structure
from lampreyib.store import Run
run=Run(sys.argv[1]); nx=int(sys.argv[2]); Kt=float(sys.argv[3]); t_a=float(sys.argv[4]); t_b=float(sys.argv[5])
g0=run.metadata['grid']; L=run.metadata['length']
h=7.5*L/nx; from scipy.fft import next_fast_len
ny=next_fast_len(int(round(3*L/h)),real=True); g=Grid(nx,ny,h)
tn=run['nodes']['t']; XX=run['nodes']['X']; com=run['energy']['com']; te=run['energy']['t']
cx=np.interp(tn,te,com[:,0]); cy=np.interp(tn,te,com[:,1])
Xrel=XX.copy(); Xrel[...,0]-=cx[:,None]; Xrel[...,1]-=cy[:,None]
Xrel[...,0]+=3*L; Xrel[...,1]+=0.5*g.Ly
def pos(t):
    tt=t_a+t
    i=np.searchsorted(tn,tt)-1; i=min(max(i,0),len(tn)-2); a=(tt-tn[i])/(tn[i+1]-tn[i])
    return (1-a)*Xrel[i]+a*Xrel[i+1]
X=pos(0.0)
st=Structure(X.copy()); st.add_targets(np.arange(st.n_nodes), Kt, X.copy())
dtc,_=stiffness_dt_limit(g,st,X); dt=0.5*dtc
ibi=IBIntegrator(FluidSolver(g),st,X=X)
print('nx',nx,'dt',dt,flush=True)
fx=[]; ts=[]; T=t_b-t_a
for k in range(int(T/dt)):
    st.set_target_positions(pos(ibi.t+0.5*dt)); ibi.step(dt); fx.append(ibi.F[:,0].sum()); ts.append(ibi.t)
fx=np.array(fx); ts=np.array(ts)
for a in np.arange(0,T,0.5):
    sel=(ts>=a)&(ts<a+0.5); print(f't {a:.1f}: mean force on fluid x {fx[sel].mean():8.2f} dyn/cm', flush=True)

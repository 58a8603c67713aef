"""Tethered swimmer with prescribed kinematics: net x-force from the targets = thrust - drag."""
import numpy as np, sys, time
from lampreyib.body import build_body, BodyConfig
from lampreyib.fluid import Grid, FluidSolver
from lampreyib.ibsolver import IBIntegrator, stiffness_dt_limit
from lampreyib.structure import Structure
from scipy.fft import next_fast_len
nx=int(sys.argv[1]); Kt=float(sys.argv[2]); T=float(sys.argv[3]); lamL=float(sys.argv[4]) if len(sys.argv)>4 else 0.8
b=build_body(BodyConfig()); L=b.length; h=7.5*L/nx
ny=next_fast_len(int(round(3*L/h)),real=True); g=Grid(nx,ny,h)
x0=3*L; y0=0.5*g.Ly
s_node=b.s_node
side=np.zeros(b.structure.n_nodes); side[b.left]=1; side[b.right]=-1
wnode=np.zeros(b.structure.n_nodes); wnode[b.left]=b.w_lat; wnode[b.right]=b.w_lat
def env(s): return L*(0.03+0.10*np.clip((s/L-0.4)/0.6,0,1)**2)  # 0.03 L mid, 0.13 L... tail A/2 envelope
def pos(t):
    s=s_node; k=2*np.pi/(lamL*L); ph=k*s-2*np.pi*t
    yc=0.5*env(s)*np.sin(ph)*min(1,t/0.5)
    slope=0.5*env(s)*k*np.cos(ph)*min(1,t/0.5)
    nrm=np.column_stack([-slope,np.ones_like(s)]); nrm/=np.linalg.norm(nrm,axis=1)[:,None]
    P=np.column_stack([x0+s, y0+yc])+(0.5*wnode*side)[:,None]*nrm
    return P
X=pos(0.0)
st=Structure(X.copy()); st.add_targets(np.arange(st.n_nodes), Kt, X.copy())
dtc,_=stiffness_dt_limit(g,st,X); dt=0.5*dtc
ibi=IBIntegrator(FluidSolver(g),st,X=X)
print('nx',nx,'Kt',Kt,'dt',dt, flush=True)
fx=[]; ts=[]
t0=time.time()
n=int(T/dt)
for k in range(n):
    st.set_target_positions(pos(ibi.t+0.5*dt))
    ibi.step(dt)
    fx.append(ibi.F[:,0].sum()); ts.append(ibi.t)
fx=np.array(fx); ts=np.array(ts)
for a in np.arange(0,T,0.5):
    sel=(ts>=a)&(ts<a+0.5); print(f't {a:.1f}-{a+0.5:.1f}: mean force on fluid x {fx[sel].mean():8.2f} dyn/cm  (thrust on body = {-fx[sel].mean():.2f})', flush=True)
d=np.abs(ibi.X-st.target_pos).max(); print('max target lag/h', d/h, 'wall', time.time()-t0)

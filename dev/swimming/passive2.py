import numpy as np, sys
from scipy.ndimage import uniform_filter
from lampreyib.body import build_body, BodyConfig
from lampreyib.fluid import Grid, FluidSolver
from lampreyib.ibsolver import IBIntegrator, stiffness_dt_limit
from lampreyib.structure import Structure
b=build_body(BodyConfig())
L=b.length; h=7.5*L/512; g=Grid(512,216,h)
X0=b.structure.X.copy(); X0[:,0]+=3*L; X0[:,1]+=0.5*g.Ly
s=b.structure
idx=b.midline; m=np.zeros(s.n_nodes,int)-1; m[idx]=np.arange(idx.size)
every=int(sys.argv[1]); kscale=float(sys.argv[2]); backend=sys.argv[3] if len(sys.argv)>3 else None
kappa=float(sys.argv[4]) if len(sys.argv)>4 else 1/3
sub=idx[::every]
X=X0[sub].copy(); n=len(sub)
st=Structure(X.copy())
d=np.diff(X,axis=0); R=np.hypot(d[:,0],d[:,1])
st.add_links(np.arange(n-1),np.arange(1,n),np.full(n-1,3.9e8/every*kscale),R)
# bending via next-nearest links
st.add_links(np.arange(n-2),np.arange(2,n),np.full(n-2,1e7/every*kscale),R[:-1]+R[1:])
xs=(X[:,0]-X[:,0].min())/L
X[:,1]+=0.3*np.sin(2*np.pi*xs)
dtc,_=stiffness_dt_limit(g,st,X); dt=0.45*dtc
import os; MU=float(os.environ.get('MU','0.01'))
KIND=os.environ.get('KIND','peskin4')
ibi=IBIntegrator(FluidSolver(g,mu=MU,kappa=kappa, backend='numpy' if backend=='numpy' else 'cython'),st,X=X, kind=KIND, backend=backend if backend=='numpy' else None)
for k in range(int(0.3/dt)):
    ibi.step(dt)
w=ibi.fluid.vorticity(); ws=uniform_filter(w,3,mode='wrap')
print('every',every,'n',n,'spacing/h',R[0]/h,'kscale',kscale,backend,'kappa',kappa,'dt', dt, 'grid-scale', np.sqrt(np.mean((w-ws)**2)).round(4), 'smooth', np.sqrt(np.mean(ws**2)).round(4), 'max|u|', np.abs(ibi.fluid.u).max().round(3))
import matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot as plt
i0=int(X[:,0].min()/h); fig,ax=plt.subplots(2,1,figsize=(10,6))
ax[0].imshow(w[90:126, i0-5:i0+75],origin='lower',cmap='RdBu_r',vmin=-np.abs(w).max()/2,vmax=np.abs(w).max()/2, interpolation='nearest')
ax[1].plot(w[90:126, i0+30],'.-'); ax[1].plot(ibi.fluid.u[90:126, i0+30]*3,'.-')
fig.savefig('/tmp/pw.png',dpi=80)
# time series at a noisy point
j, i = np.unravel_index(np.argmax(np.abs(w - ws)), w.shape)
ts=[]
for k in range(200):
    ibi.step(dt); ts.append(ibi.fluid.vorticity()[j, i])
ts=np.array(ts); print('point series', ts[:40].round(1))
f=np.abs(np.fft.rfft(ts-ts.mean())); print('dominant period (steps)', 200/ (np.argmax(f[1:])+1))

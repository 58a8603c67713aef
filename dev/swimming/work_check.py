import h5py, numpy as np, sys
for run in sys.argv[1:]:
    f=h5py.File(run+'/run.h5','r')
    t=f['muscle/t'][:]; F=f['muscle/force'][:].astype(float); L=f['muscle/L'][:].astype(float)*f['static/L0'][:]
    w=(t>=2)&(t<=4)
    # per-step accumulated
    te=f['energy/t'][:]; Wp=f['energy/W_pos'][:]; Wn=f['energy/W_neg'][:]
    i0,i1=np.searchsorted(te,2), np.searchsorted(te,4)
    dWp=(Wp[i1]-Wp[i0]).sum(); dWn=(Wn[i1]-Wn[i0]).sum()
    # from 100 Hz samples: trapezoid force x dL
    ti=np.flatnonzero(w)
    dL=np.diff(L[ti],axis=0); Fm=0.5*(F[ti][1:]+F[ti][:-1])
    p=-Fm*dL
    print(run.split('/')[-1], f"per-step: W+ {dWp:.3g} W- {dWn:.3g} ratio {dWn/dWp:.2f} net {dWp+dWn:.3g} | 100 Hz: W+ {p[p>0].sum():.3g} W- {p[p<0].sum():.3g} ratio {p[p<0].sum()/p[p>0].sum():.2f} net {p.sum():.3g}")

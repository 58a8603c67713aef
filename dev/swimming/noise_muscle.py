import sys, numpy as np
from lampreyib.store import Run
from lampreyib.analysis import analyze
for d in sys.argv[1:]:
    r=Run(d); m=r['muscle']; e=r['energy']; t=np.asarray(m['t'])
    vc=np.asarray(m['vc'])[t>1]; d2=np.diff(vc,2,axis=0)
    te=np.asarray(e['t']); s=(te>=1)
    i0,i1=np.where(s)[0][[0,-1]]
    Wp=np.asarray(e['W_pos'])[[i0,i1]].sum(1); Wn=np.asarray(e['W_neg'])[[i0,i1]].sum(1)
    a=analyze(d)
    print(d, f"vc rms {np.sqrt((vc**2).mean()):.3f} 2nd-diff rms {np.sqrt((d2**2).mean()):.3f}  W-/W+ {(Wn[1]-Wn[0])/(Wp[1]-Wp[0]):.2f}  U {a['U_Ls']:.3f} A {a['A_L']:.3f} lam {a['wavelength_L']:.2f}")

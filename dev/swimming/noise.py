import sys
argv=sys.argv[1:]; sys.argv=['x']
from lampreyib.config import profile
from lampreyib.swimmer import Swimmer
import numpy as np
code=argv[0]; prof=argv[1]; T=float(argv[2])
for dt in [float(x) for x in argv[3:]]:
    cfg = profile(prof, code); cfg.numerics.dt=dt
    sw = Swimmer(cfg, check_dt=False)
    n=int(T/dt)
    for k in range(n): sw.step()
    w=sw.ib.fluid.vorticity()
    # grid-scale content: vorticity after a 3x3 box smoothing vs raw
    from scipy.ndimage import uniform_filter
    ws=uniform_filter(w,3,mode='wrap')
    hi=np.sqrt(np.mean((w-ws)**2)); lo=np.sqrt(np.mean(ws**2))
    com=sw.body.centre_of_mass(sw.ib.X)
    print(prof, code, dt, 'rms vort smooth', lo.round(3), 'grid-scale', hi.round(3), 'max', np.abs(w).max().round(1), 'com', com.round(3), flush=True)

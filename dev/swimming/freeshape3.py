import numpy as np, sys, time
import os; exec(open(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'tether2.py')).read().split("X=pos(0.0)")[0])
X=pos(0.0)
st=Structure(X.copy()); st.add_targets(np.arange(st.n_nodes), Kt, X.copy())
dtc,_=stiffness_dt_limit(g,st,X); dt=0.5*dtc
def ff(t, Xh, V):
    P=pos(t); P[:,0]+=Xh[:,0].mean()-P[:,0].mean()
    return Kt*(P-Xh)
ibi=IBIntegrator(FluidSolver(g),None,X=X,force_fn=ff)
T=t_b-t_a
for k in range(int(T/dt)):
    ibi.step(dt)
    if k % int(0.25/dt)==0:
        print(round(ibi.t,2),'mean X', round(ibi.X[:,0].mean(),3), 'mean U', round(ibi.U[:,0].mean(),3), 'sum Fx', round(ibi.F[:,0].sum(),6), flush=True)

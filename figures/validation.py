"""Figures and tables of the chapter "Validating the solver", from the committed data in
figures/data/validation/ (written by ``lampreyib validate CASE --out ...`` and
``lampreyib bench fluid --json``). Nothing here runs a simulation.

    python figures/validation.py        # writes figures/out/validation_*.png
"""
import json
import os

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "data", "validation")
OUT = os.path.join(HERE, "out")


def load(name):
    """The committed result `name` (taylor-green, membrane, cylinder, stability, bench_fluid)."""
    with open(os.path.join(DATA, name + ".json")) as f:
        return json.load(f)


def load_npz(name):
    p = os.path.join(DATA, name + ".npz")
    if not os.path.exists(p):
        return None
    with np.load(p) as d:
        return {k: d[k] for k in d.files}


def md_table(header, rows):
    """A Markdown table from a header list and rows of already formatted cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join([" --- "] * len(header)) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def provenance_line(d):
    p = d.get("provenance", {})
    wall = d.get("wall_total_s", d.get("wall_s"))
    w = f", wall time {wall:.0f} s" if wall is not None else ""
    return (f"commit `{p.get('git_commit', '?')[:10]}`{' (+ local changes)' if p.get('git_dirty') else ''}, "
            f"machine `{p.get('machine', '?')}` ({p.get('cpu', '?')}), {p.get('date_utc', '?')}{w}")


# ----------------------------------------------------------------------------------------


def fig_taylor_green(d=None):
    import matplotlib.pyplot as plt

    d = d or load("taylor-green")
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    h = np.array([r["h"] for r in d["grids"]])
    e = np.array([r["error_rms"] for r in d["grids"]])
    ax[0].loglog(h, e, "o-", label=f"ν = {d['config']['nu']} (fit order {d['order']:.2f})")
    hi = d.get("high_re")
    if hi:
        eh = np.array([r["error_rms"] for r in hi["rows"]])
        ax[0].loglog(1.0 / np.array([r["n"] for r in hi["rows"]]), eh, "s--",
                     label=f"ν = {hi['nu']} (fit order {hi['order']:.2f})")
    ax[0].loglog(h, e[-1] * (h / h[-1]) ** 2, "k:", label="slope 2")
    ax[0].set_xlabel("h (dt ∝ h)")
    ax[0].set_ylabel("rms velocity error at t = T")
    ax[0].legend(fontsize=8)
    ax[0].set_title("space and time, vs exact solution")
    ts = d["time_study"]["rows"]
    dt = np.array([r["dt"] for r in ts])
    et = np.array([r["error_rms"] for r in ts])
    ax[1].loglog(dt, et, "o-", label=f"{d['time_study']['n']}² grid (order {d['order_time']:.2f})")
    ax[1].loglog(dt, et[-1] * (dt / dt[-1]) ** 2, "k:", label="slope 2")
    ax[1].set_xlabel("dt")
    ax[1].set_ylabel("rms difference to dt/16 reference")
    ax[1].legend(fontsize=8)
    ax[1].set_title("time, fixed grid")
    fig.tight_layout()
    return fig


def table_taylor_green(d=None):
    d = d or load("taylor-green")
    rows = []
    for k, r in enumerate(d["grids"]):
        o = "" if k == 0 else f"{d['order_pairs'][k - 1]:.2f}"
        rows.append([f"{r['n']}²", f"{r['dt']:.3g}", r["steps"], f"{r['error_rms']:.3e}", o,
                     f"{r['max_divergence']:.1e}"])
    return md_table(["grid", "dt", "steps", "rms error", "order", "max abs(D u)"], rows)


def fig_membrane(d=None):
    import matplotlib.pyplot as plt

    d = d or load("membrane")
    s = d["series"]
    t = np.array(s["t"])
    A = np.array(s["area"])
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.4))
    ax[0].plot(t, np.array(s["r_max"]), label="max radius")
    ax[0].plot(t, np.array(s["r_min"]), label="min radius")
    ax[0].axhline(d["r_equilibrium_predicted"], color="k", ls=":", label="sqrt(A0/π)")
    ax[0].set_xlabel("t")
    ax[0].set_ylabel("distance of the nodes from the centroid")
    ax[0].legend(fontsize=8)
    ax[1].plot(t, 100 * (A / A[0] - 1))
    ax[1].set_xlabel("t")
    ax[1].set_ylabel("area change (% of A0)")
    fig.tight_layout()
    return fig


def fig_cylinder(d=None):
    import matplotlib.pyplot as plt

    d = d or load("cylinder")
    s = d["series"]
    t = np.array(s["t"])
    fig = plt.figure(figsize=(10, 6.2))
    ax1 = fig.add_subplot(2, 2, 1)
    ax1.plot(t, s["Cd"], lw=0.8)
    ax1.set_ylim(1.0, 2.0)
    ax1.axhspan(1.30, 1.45, color="g", alpha=0.15, label="published range")
    ax1.axvline(d["config"]["T"] - d["config"]["T_avg"], color="k", ls=":", lw=0.8)
    ax1.set_xlabel("t U/D")
    ax1.set_ylabel("C_D")
    ax1.legend(fontsize=8)
    ax2 = fig.add_subplot(2, 2, 2)
    ax2.plot(t, s["Cl"], lw=0.8)
    ax2.axvline(d["config"]["T"] - d["config"]["T_avg"], color="k", ls=":", lw=0.8)
    ax2.set_xlabel("t U/D")
    ax2.set_ylabel("C_L")
    z = load_npz("cylinder")
    if z is not None and "vorticity" in z:
        ax3 = fig.add_subplot(2, 1, 2)
        w = z["vorticity"]
        hh = float(z["vorticity_h"])
        ny, nx = w.shape
        ax3.imshow(w, origin="lower", extent=[0, nx * hh, 0, ny * hh], cmap="RdBu_r", vmin=-3, vmax=3)
        c = d["config"]
        ax3.add_patch(plt.Circle((c["xc"], c["yc"]), 0.5 * c["D"], fill=False, color="k", lw=0.8))
        ax3.axvspan(c["fringe"][0], c["fringe"][1], color="0.5", alpha=0.25)
        ax3.set_xlabel("x / D")
        ax3.set_ylabel("y / D")
        ax3.set_title(f"vorticity at t = {c['T']:g} D/U (grey: fringe)")
    fig.tight_layout()
    return fig


def table_cylinder(d=None):
    d = d or load("cylinder")
    rows = [[p["source"], f"{p['St']:.3f}", f"{p['Cd']:.3f}"] for p in d["published"]]
    rows.append([f"**this solver** ({d['config']['cells_per_D']} cells/D)", f"**{d['St']:.3f}**",
                 f"**{d['Cd']:.3f}**"])
    return md_table(["source", "St", "mean C_D"], rows)


def fig_stability(d=None):
    import matplotlib.pyplot as plt

    d = d or load("stability")
    rows = d["rows"]
    n = np.array([r["n"] for r in rows])
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.semilogy(n, [r["dt_limit_estimate"] for r in rows], "o-", label="estimate 2 sqrt(ρ/λmax)")
    ax.semilogy(n, [r["dt_measured_stable"] for r in rows], "v", label="largest stable dt measured")
    ax.semilogy(n, [r["dt_measured_unstable"] for r in rows], "^", label="smallest unstable dt measured")
    ax.semilogy(n, [r["safe_dt"] for r in rows], "k:", label="safe_dt (0.8 × estimate)")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("cells per side (h = 1/n)")
    ax.set_ylabel("dt")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def table_stability(d=None):
    d = d or load("stability")
    rows = [[f"{r['n']}²", r["points"], f"{r['dt_limit_estimate']:.4g}", f"{r['dt_measured_stable']:.4g}",
             f"{r['dt_measured_unstable']:.4g}", f"{r['measured_over_estimate']:.3f}", f"{r['safe_dt']:.4g}"]
            for r in d["rows"]]
    return md_table(["grid", "points", "estimate Δt_c", "stable", "unstable", "measured / estimate", "safe_dt"],
                    rows)


def table_bench(d=None):
    d = d or load("bench_fluid")
    rows = [[f"{s['nx']} × {s['ny']}", f"{s['step_ms']:.2f}", f"{s['fft_floor_ms']:.2f}",
             f"{s['step_ms'] / s['fft_floor_ms']:.2f}"] for s in d["scaling"]]
    return md_table(["grid", "step (ms)", "FFT floor (ms)", "ratio"], rows)


def main():
    import matplotlib

    matplotlib.use("Agg")
    os.makedirs(OUT, exist_ok=True)
    for name, f in (("taylor-green", fig_taylor_green), ("membrane", fig_membrane), ("cylinder", fig_cylinder),
                    ("stability", fig_stability)):
        if os.path.exists(os.path.join(DATA, name + ".json")):
            f().savefig(os.path.join(OUT, f"validation_{name}.png"), dpi=120)
            print("wrote", os.path.join(OUT, f"validation_{name}.png"))


if __name__ == "__main__":
    main()

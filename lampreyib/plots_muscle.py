"""Fig. 4 of the paper: the single-segment model against the measured work loops.

:func:`make_figure` draws the ten phases (force above, imposed length below, stimulus shaded);
:func:`summary_figure` the peak force, net work and RMS error per phase of one or more
:func:`lampreyib.muscle.fig4_table` results. Both return a Matplotlib figure made with pyplot,
so it shows in a notebook and saves with ``fig.savefig``. Used by ``lampreyib muscle fig4 --out``,
``figures/fig04_workloops.py`` and the book's chapter "The muscle model".
"""
import numpy as np

from . import muscle as m

MODEL = "k"        #: model curves (the paper's black)
DATA = "tab:blue"  #: measured data (the paper's dotted blue)


def _load(data):
    if data is not None:
        return data, None
    path = m.default_data_path()
    if not path.exists():
        return None, f"measured data not found at {path}: model only"
    return m.load_williams(path), None


def make_figure(code="VLWσ", params=None, data=None, dt=2.5e-5, fitted=None):
    """Ten panels, one per stimulus phase: model (black) and measured (blue dotted) force Pc = F/P0
    over one 1-s cycle, the imposed length L/L0 below. ``data``: a :class:`lampreyib.muscle.WorkLoopData`
    (default: :func:`lampreyib.muscle.load_williams`; model only, said in the title, if it is
    absent). ``fitted``: optional second parameter set drawn in orange (e.g. the fit)."""
    import matplotlib.pyplot as plt

    p = params or m.TABLE1
    data, note = _load(data)
    trs = m.work_loops(m.PHASES, code, p, dt)
    trf = m.work_loops(m.PHASES, code, fitted, dt) if fitted is not None else None
    fig = plt.figure(figsize=(12, 5.6), constrained_layout=True)
    outer = fig.add_gridspec(2, 5)
    for i, tr in enumerate(trs):
        g = outer[i // 5, i % 5].subgridspec(2, 1, height_ratios=[3, 1], hspace=0.05)
        ax = fig.add_subplot(g[0])
        axl = fig.add_subplot(g[1], sharex=ax)
        ax.axvspan(0, m.DUTY, color="0.93", zorder=0)
        ax.plot(tr.t, tr.Pc, color=MODEL, lw=1.2, label="model (Table 1)")
        if trf is not None:
            ax.plot(trf[i].t, trf[i].Pc, color="tab:orange", lw=1.0, label="model (fitted)")
        axl.plot(tr.t, tr.L, color=MODEL, lw=1)
        if data is not None:
            ax.plot(data.t, data.F[:, i] / p.P0, ls=":", color=DATA, lw=1.5, label="measured")
            ok = np.isfinite(data.L[:, i])
            axl.plot(data.length_times()[ok], data.L[ok, i], ls=":", color=DATA, lw=1.5)
        ax.set_title(f"φ = {tr.phase:.1f}", fontsize=9)
        ax.set_ylim(-0.1, 1.65)
        ax.tick_params(labelbottom=False, labelsize=7)
        axl.tick_params(labelsize=7)
        axl.set_ylim(0.86, 0.97)
        if i % 5 == 0:
            ax.set_ylabel("$P_c$ = F/P0")
            axl.set_ylabel("L/L0", fontsize=8)
        if i >= 5:
            axl.set_xlabel("t (s)")
        if i == 0:
            ax.legend(fontsize=7, loc="upper right")
    title = f"Fig. 4 — code {m.parse_code(code).name}, lc0 = {p.lc0:g}, P0 = {p.P0:g} mN/mm²"
    if note:
        title += f"\n({note})"
    fig.suptitle(title, fontsize=11)
    return fig


def summary_figure(tables, labels):
    """Peak force, net work and RMS error per phase for one or more fig4_table results."""
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 3, figsize=(12, 3.4), constrained_layout=True)
    ph = np.array(tables[0]["phases"])
    w = 0.8 / (len(tables) + 1)
    has_data = "data_peak" in tables[0]
    for k, (tab, lab) in enumerate(zip(tables, labels)):
        axs[0].bar(ph + (k - len(tables) / 2) * w * 0.1, tab["model_peak"], width=w * 0.1, label=lab)
        axs[1].bar(ph + (k - len(tables) / 2) * w * 0.1, tab["model_work"], width=w * 0.1, label=lab)
        if has_data:
            axs[2].plot(ph, tab["rms"], "o-", label=lab)
    if has_data:
        axs[0].plot(ph, tables[0]["data_peak"], "s", color=DATA, ms=6, mfc="none", mew=1.5, label="measured")
        axs[1].plot(ph, tables[0]["data_work"], "s", color=DATA, ms=6, mfc="none", mew=1.5, label="measured")
    axs[0].set(xlabel="phase φ", ylabel="peak force (mN/mm²)")
    axs[1].set(xlabel="phase φ", ylabel="net work ∮F(−dL) (mN/mm²·mm)")
    axs[1].axhline(0, color="0.5", lw=0.8)
    axs[2].set(xlabel="phase φ", ylabel="RMS error (mN/mm²)", ylim=(0, None))
    for a in axs:
        a.legend(fontsize=7)
    return fig

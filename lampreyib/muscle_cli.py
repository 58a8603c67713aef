"""`lampreyib muscle …`: Fig. 4 against the measured work loops, the fit, the energetics."""
import sys

import numpy as np

from . import muscle as m
from .errors import LampreyError
from .run_cli import dumps


def add_arguments(p):
    sub = p.add_subparsers(dest="muscle_command", metavar="ACTION", required=True)
    common = []
    f4 = sub.add_parser("fig4", help="model against measured work loops, per phase")
    fit = sub.add_parser("fit", help="least-squares fit of k1, k2, k30, k40, km1, km2, ms, ds")
    en = sub.add_parser("energetics", help="positive/negative work and metabolic cost per phase")
    for q in (f4, fit, en):
        q.add_argument("--json", action="store_true", help="print JSON")
        q.add_argument("--code", default="VLWσ", help="swimmer code (default VLWσ; s or sigma for σ)")
        q.add_argument("--lc0", type=float, default=None, help="optimal length (default Table 1: 0.91)")
        q.add_argument("--P0", type=float, default=None, help="isometric stress, mN/mm² (default 60.86)")
        q.add_argument("--dt", type=float, default=2.5e-5, help="time step, s (default 2.5e-5)")
        common.append(q)
    for q in (f4, fit):
        q.add_argument("--data", default=None,
                       help="measured work-loop CSV (default: $LAMPREYIB_WILLIAMS_DATA if set, else "
                            "T. L. Williams' recordings shipped with lampreyib)")
    f4.add_argument("--out", default=None, help="also save the figure to this file (PNG/PDF/SVG)")
    fit.add_argument("--starts", type=int, default=6, help="number of starting points (default 6)")
    fit.add_argument("--seed", type=int, default=0)
    en.add_argument("--omega", type=float, nargs="+", default=[0.0, 0.2, 0.5, 1.0],
                    help="relative costs of negative work (default 0 0.2 0.5 1)")


def _params(args):
    ch = {}
    if args.lc0 is not None:
        ch["lc0"] = args.lc0
    if args.P0 is not None:
        ch["P0"] = args.P0
    return m.TABLE1.replace(**ch)


def _data(args, required):
    """Load the data: --data, else $LAMPREYIB_WILLIAMS_DATA, else the packaged file. A path given
    by either must exist (a one-line error otherwise); only the packaged file may be absent."""
    if args.data is not None:
        return m.load_williams(args.data), None
    path = m.default_data_path()   # FileNotFoundError if $LAMPREYIB_WILLIAMS_DATA names no file
    if not path.exists():
        if required:
            raise FileNotFoundError(f"measured work-loop data not found at {path} (pass --data)")
        return None, f"measured data not found at {path}; showing the model only"
    return m.load_williams(path), None


def _table(rows, header):
    w = [max(len(str(h)), *(len(f"{r[i]}") for r in rows)) for i, h in enumerate(header)]
    line = "  ".join(str(h).rjust(w[i]) for i, h in enumerate(header))
    return "\n".join([line] + ["  ".join(f"{r[i]}".rjust(w[i]) for i in range(len(header))) for r in rows])


def main(args):
    if args.dt <= 0 or not np.isfinite(args.dt):
        raise LampreyError(f"--dt must be a positive number, got {args.dt}")
    p = _params(args)
    if args.muscle_command == "fig4":
        data, note = _data(args, required=False)
        tab = m.fig4_table(args.code, p, data, args.dt)
        if data is not None:
            tab["lc0_P0_rms"] = m.compare_lc0_P0(data, args.code, args.dt)
        else:
            tab["data"] = None
            tab["note"] = note
        if args.out:
            import matplotlib
            if "matplotlib.pyplot" not in sys.modules:
                matplotlib.use("Agg")   # a file is all the command writes: no window
            import matplotlib.pyplot as plt
            from .plots_muscle import make_figure
            fig = make_figure(code=args.code, params=p, data=data, dt=args.dt)
            fig.savefig(args.out, dpi=120)
            plt.close(fig)
        if args.json:
            print(dumps(tab, indent=1))
            return 0
        if note:
            print(note)
        hdr = ["phase", "model peak", "model work"] + (["data peak", "data work", "RMS"] if data else [])
        rows = []
        for i, ph in enumerate(tab["phases"]):
            r = [f"{ph:.1f}", f"{tab['model_peak'][i]:.1f}", f"{tab['model_work'][i]:.2f}"]
            if data:
                r += [f"{tab['data_peak'][i]:.1f}", f"{tab['data_work'][i]:.2f}", f"{tab['rms'][i]:.2f}"]
            rows.append(r)
        print(f"Fig. 4, code {tab['code']}, lc0 = {p.lc0:g}, P0 = {p.P0:g} mN/mm² "
              "(peak and RMS in mN/mm²; work ∮F·(−dL) in mN/mm²·mm)")
        print(_table(rows, hdr))
        if data:
            print(f"overall RMS {tab['rms_all']:.2f} mN/mm²")
            for r in tab["lc0_P0_rms"]:
                print(f"  Table 1 with lc0 = {r['lc0']:<6g} P0 = {r['P0']:<6g}: RMS {r['rms']:.2f} mN/mm²")
        return 0
    if args.muscle_command == "fit":
        if args.starts < 1:
            raise LampreyError(f"--starts must be at least 1, got {args.starts}")
        data, _ = _data(args, required=True)
        results, summary = m.fit_multistart(data, n_starts=args.starts, seed=args.seed, params=p,
                                            code=args.code, dt=args.dt)
        best = min(results, key=lambda r: r.rms)
        table_rms = m.fig4_table(args.code, p, data, args.dt)["rms_all"]
        out = {"code": args.code, "lc0": p.lc0, "P0": p.P0, "table1": {n: getattr(m.TABLE1, n) for n in m.FIT_NAMES},
               "table1_rms": table_rms, "best": best.values, "best_rms": best.rms,
               "starts": [{"start": r.x0, "values": r.values, "rms": r.rms, "nfev": r.nfev,
                           "wall_s": r.wall_s, "success": r.success} for r in results],
               "summary": summary}
        if args.json:
            print(dumps(out, indent=1))
            return 0
        rows = [[n, f"{getattr(m.TABLE1, n):.4g}", f"{best.values[n]:.4g}",
                 f"{summary['rel_spread'][n]:.2e}"] for n in m.FIT_NAMES]
        print(f"fit of {len(m.FIT_NAMES)} parameters to {data.phases.size} traces, {args.starts} starts, "
              f"lc0 = {p.lc0:g}, P0 = {p.P0:g}")
        print(_table(rows, ["parameter", "Table 1", "fitted", "spread over starts"]))
        print(f"RMS error: Table 1 {table_rms:.3f}, fitted {best.rms:.3f} mN/mm² "
              f"(range over starts {summary['rms_min']:.4f}-{summary['rms_max']:.4f}); "
              f"{summary['wall_s_mean']:.2f} s per fit")
        return 0
    if args.muscle_command == "energetics":
        if any(o < 0 for o in args.omega):
            raise LampreyError("--omega values must be >= 0")
        en = m.energetics(code=args.code, params=p, dt=args.dt, omegas=args.omega)
        if args.json:
            print(dumps(en, indent=1))
            return 0
        hdr = ["phase", "W+", "W-", "net"] + [f"cost ω={o:g}" for o in args.omega]
        rows = [[f"{ph:.1f}", f"{en['W_pos'][i]:.2f}", f"{en['W_neg'][i]:.2f}", f"{en['W_net'][i]:.2f}"]
                + [f"{en['cost'][float(o)][i]:.2f}" for o in args.omega] for i, ph in enumerate(en["phases"])]
        print(f"work-loop energetics, code {en['code']} (mN/mm²·mm per cycle)")
        print(_table(rows, hdr))
        return 0
    raise LampreyError(f"unknown muscle action {args.muscle_command}")

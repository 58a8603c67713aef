"""`lampreyib bench muscle|fluid|swimmer`: measured timings and ratios (never asserted in tests)."""
import platform
import time

import numpy as np

from .run_cli import dumps


def add_arguments(p):
    p.add_argument("target", choices=["muscle", "fluid", "swimmer"], help="what to benchmark")
    p.add_argument("--profile", choices=["quick", "paper"], default="paper", help="(swimmer) the profile (default paper)")
    p.add_argument("--steps", type=int, default=400, help="(swimmer) steps timed (default 400)")
    p.add_argument("--scheme", choices=["explicit", "implicit"], default=None,
                   help="(swimmer) time this coupled scheme (numerics.scheme) from t = 0: implicit at --dt-factor × "
                        "the explicit stiff-link limit with no muscle rate filter, explicit at the profile's dt "
                        "(at most 0.8 × the limit)")
    p.add_argument("--compare", action="store_true",
                   help="(swimmer) time both schemes in this process, in alternating rounds, and print speedup")
    p.add_argument("--nx", type=int, default=None, help="(swimmer) cells across the domain (default: the profile's)")
    p.add_argument("--code", default="VLWσ", help="(swimmer) the swimmer code (default VLWσ)")
    p.add_argument("--dt-factor", type=float, default=None,
                   help="(swimmer, implicit) dt as a multiple of the explicit limit (default 10)")
    p.add_argument("--rate-filter", type=float, default=None,
                   help="(swimmer, implicit) numerics.muscle_rate_filter_s (default 0: none)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--fit", action="store_true", help="(muscle) also time one full least-squares fit")
    p.add_argument("--repeat", type=int, default=5, help="repeats; the best is reported (default 5)")
    p.add_argument("--out", default=None, help="also write the results with provenance to this JSON file")


def _best(fn, repeat):
    ts = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def bench_muscle(repeat=5, with_fit=False):
    """Segment steps per second of the compiled kernel and of the NumPy reference at N = 560,
    and the wall time of the whole Fig. 4 protocol (10 phases × 40,000 steps, one cycle)."""
    from . import muscle as m

    n = 560
    rng = np.random.default_rng(0)
    s0 = m.initial_state(n)
    s0[3] = rng.uniform(0, 0.5, n)
    L = rng.uniform(0.88, 0.96, n)
    V = rng.uniform(-0.3, 0.3, n)
    u = np.ones(n)
    nsteps_c, nsteps_np = 2000, 200

    bank = m.MuscleBank(n, "VLWσ", state=s0)
    bank.check(L, V, u)

    def run_c():
        bank.state[:] = s0
        for _ in range(nsteps_c):
            bank.step(L, V, u, 2.5e-5)

    def run_np():
        s = s0.copy()
        for _ in range(nsteps_np):
            m.step_numpy(s, L, V, u, 2.5e-5, code="VLWσ")

    tc = _best(run_c, repeat) / nsteps_c
    tn = _best(run_np, repeat) / nsteps_np
    out = {
        "n_segments": n,
        "segment_steps_per_s": {"cython": n / tc, "numpy": n / tn},
        "ratio": tn / tc,
        "step_us": {"cython": tc * 1e6, "numpy": tn * 1e6},
        "fig4_protocol_s": _best(lambda: m.work_loops(record_every=200), repeat),
        "fig4_protocol_full_record_s": _best(lambda: m.work_loops(), repeat),
        "fig4_segment_steps": 10 * 40001,
        "machine": {"node": platform.node(), "processor": platform.processor() or platform.machine(),
                    "python": platform.python_version()},
        "notes": "cython: MuscleBank.step, the swimmer's call (one kernel call per step); "
                 "numpy: step_numpy, the reference. fig4_protocol_s records Pc at the data's 5 ms sampling, as the fit does; "
                 "fig4_protocol_full_record_s records all 11 variables at every step.",
    }
    if with_fit:
        data = m.load_williams()
        r = m.fit(data)
        out["fit_s"] = r.wall_s
        out["fit_nfev"] = r.nfev
    return out


def main(args):
    if args.target == "muscle":
        res = bench_muscle(args.repeat, args.fit)
    elif args.target == "swimmer":
        from . import bench_swimmer
        from .codes import parse_code

        args.code = parse_code(args.code).name   # an unknown code: the one-line error of run

        if args.scheme or args.compare or args.nx:
            schemes = ("explicit", "implicit") if args.compare else (args.scheme or "explicit",)
            res = bench_swimmer.run_schemes(args.profile, args.code, args.nx, schemes, steps=args.steps,
                                            dt_factor=args.dt_factor, rate_filter=args.rate_filter)
            if not args.compare:
                res = dict(res[schemes[0]], notes=res["notes"])
        else:
            res = bench_swimmer.run(args.profile, args.code, steps=args.steps)
    else:
        from . import bench_fluid

        res = bench_fluid.run()
    if args.out:
        from .validate import provenance

        rec = dict(res, provenance=provenance(), command=f"lampreyib bench {args.target} --json"
                   + (f" --profile {args.profile} --steps {args.steps}" if args.target == "swimmer" else "")
                   + "".join(f" --{k.replace('_', '-')} {v}" for k, v in (("scheme", args.scheme), ("nx", args.nx),
                                                                          ("dt_factor", args.dt_factor),
                                                                          ("rate_filter", args.rate_filter))
                             if args.target == "swimmer" and v is not None)
                   + (" --compare" if args.target == "swimmer" and args.compare else ""))
        with open(args.out, "w") as fh:
            fh.write(dumps(rec, indent=1))
    if args.json:
        print(dumps(res, indent=1))
    else:
        for k, v in res.items():
            print(f"{k}: {v}")
    return 0

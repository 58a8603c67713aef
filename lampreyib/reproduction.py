"""What the paper reports, and ours beside it (Hamlet, Fauci & Tytell 2015, §3 and §4).

``PAPER`` lists the numbers and the quantitative claims of the paper's Results and
Discussion (paper §3 and §4), each with the paper's wording and section. :func:`table` computes
our value for each from the stored swimmer runs (one folder per code under the data root,
read with :func:`lampreyib.analysis.analyze`) and returns rows ``{quantity, paper, ours,
note}``. A quantity whose runs are missing gets ``ours = None`` and a note saying which runs
are missing: no number is ever filled in by hand. :func:`markdown` writes the rows as a markdown
table (each distinct part of a note once per cell), :func:`headline_markdown` the headline rows
of the book's first page.

Groups: "stiff" is the mean over every stored code whose series spring is stiff (``S``) or
calcium-dependent (``σ``), "soft" the mean over the codes with the soft spring (``0``); single
codes are named. Ratios are taken between the named codes (or, for "without velocity
dependence", over every pair of codes that differ only in ``V``).

Amplitude. The paper defines A as the distance between the extreme lateral positions of the
tail tip (peak to peak), but its A ≈ 0.12 L, U ≈ 0.5 L/s and St = fA/U ≈ 0.5 are consistent
only if its A is half the peak-to-peak excursion (0.12 L peak to peak would give St ≈ 0.24).
:func:`lampreyib.analysis.analyze` reports ``A_L`` peak to peak, as defined, and its St uses
that; the table shows both ``A_L`` and ``A_L/2`` against the paper's A.
"""
from __future__ import annotations

import os

import numpy as np

from .analysis import analyze
from .codes import ALL, SPRING_SOFT, parse_code
from .errors import LampreyError
from .store import code_dir

#: the swimmer groups of §3.5
STIFF, SOFT = "stiff", "soft"

#: the note of the amplitude rows of :func:`table`
AMPLITUDE_NOTE = ("paper defines A peak to peak, but its A, U and St agree only if A is half the "
                  "peak-to-peak excursion; our A_L is peak to peak (and our St uses it)")

#: The paper's numbers: key, the quantity, the group or codes it concerns, the paper's value
#: (a number, a (low, high) range, or a code), its wording and its section.
PAPER = [
    {"key": "U_stiff", "quantity": "swimming speed U (L/s), stiff and σ springs", "group": STIFF,
     "metric": "U_Ls", "paper": 0.5, "section": "3.5",
     "wording": "swimmers generally reached a swimming speed of approximately 0.5 L s−1"},
    {"key": "A_stiff", "quantity": "tail-beat amplitude A (L), stiff and σ springs: our A_L (peak to peak)",
     "group": STIFF, "metric": "A_L", "paper": 0.12, "section": "3.5", "amplitude": "pp",
     "wording": "a tail beat amplitude of about 0.12 L"},
    {"key": "A2_stiff", "quantity": "tail-beat amplitude A (L), stiff and σ springs: our A_L/2 (half excursion)",
     "group": STIFF, "metric": "A_L", "paper": 0.12, "section": "3.5", "amplitude": "half",
     "wording": "a tail beat amplitude of about 0.12 L"},
    {"key": "Re_stiff", "quantity": "Reynolds number Re, stiff and σ springs", "group": STIFF, "metric": "Re",
     "paper": 8000, "section": "3.5", "wording": "Re around 8000"},
    {"key": "St_stiff", "quantity": "Strouhal number St, stiff and σ springs", "group": STIFF, "metric": "St",
     "paper": 0.5, "section": "3.5", "wording": "a Strouhal number of around 0.5"},
    {"key": "c_stiff", "quantity": "body wave speed (L/s), stiff and σ springs", "group": STIFF,
     "metric": "wave_speed_Ls", "paper": 0.75, "section": "3.5",
     "wording": "Wave speed and wavelength were fairly consistent at 0.75 L/s and 0.8 L"},
    {"key": "lam_stiff", "quantity": "body wavelength (L), stiff and σ springs", "group": STIFF,
     "metric": "wavelength_L", "paper": 0.8, "section": "3.5",
     "wording": "Wave speed and wavelength were fairly consistent at 0.75 L/s and 0.8 L"},
    {"key": "lag_stiff", "quantity": "neuromechanical phase lag, stiff and σ springs", "group": STIFF,
     "metric": "phase_lag", "paper": 0.14, "section": "3.5",
     "wording": "resulting in a neuromechanical phase lag of about 0.14"},
    {"key": "A_soft", "quantity": "tail-beat amplitude A (L), soft spring: our A_L (peak to peak)", "group": SOFT,
     "metric": "A_L", "paper": 0.08, "section": "3.5", "amplitude": "pp",
     "wording": "much lower tail beat amplitudes (0.08 L on average)"},
    {"key": "A2_soft", "quantity": "tail-beat amplitude A (L), soft spring: our A_L/2 (half excursion)",
     "group": SOFT, "metric": "A_L", "paper": 0.08, "section": "3.5", "amplitude": "half",
     "wording": "much lower tail beat amplitudes (0.08 L on average)"},
    {"key": "U_soft", "quantity": "swimming speed U (L/s), soft spring", "group": SOFT, "metric": "U_Ls",
     "paper": 0.30, "section": "3.5", "wording": "and swimming speeds (0.30 L/s)"},
    {"key": "St_soft", "quantity": "Strouhal number St, soft spring", "group": SOFT, "metric": "St",
     "paper": 0.60, "section": "3.5", "wording": "corresponding to a much higher Strouhal number (0.60)"},
    {"key": "lam_soft", "quantity": "body wavelength (L), soft spring", "group": SOFT, "metric": "wavelength_L",
     "paper": 0.67, "section": "3.5", "wording": "Body wavelength in these swimmers was shorter (0.67 L)"},
    {"key": "lag_soft", "quantity": "neuromechanical phase lag, soft spring", "group": SOFT, "metric": "phase_lag",
     "paper": 0.281, "section": "3.5", "wording": "leading to a larger neuromechanical phase lag (0.281)"},
    {"key": "U_000S", "quantity": "swimming speed U (L/s) of 000S", "group": "000S", "metric": "U_Ls",
     "paper": 0.51, "section": "3.1",
     "wording": "the swimmer without nonlinearities (000S) swims very slightly faster … (0.51 L s−1 vs 0.50 L s−1)"},
    {"key": "U_VLWs", "quantity": "swimming speed U (L/s) of VLWσ", "group": "VLWσ", "metric": "U_Ls",
     "paper": 0.50, "section": "3.1",
     "wording": "the swimmer without nonlinearities (000S) swims very slightly faster … (0.51 L s−1 vs 0.50 L s−1)"},
    {"key": "lead_6s", "quantity": "distance 000S is ahead of VLWσ at t = 6 s (L; > 0: ahead)",
     "kind": "lead", "codes": ("000S", "VLWσ"), "at": 6.0, "paper": "> 0", "section": "3.1",
     "wording": "The two effects allow the lamprey without nonlinearities to pull ahead of the nonlinear "
                "model by t = 6.0 s"},
    {"key": "CoT_max", "quantity": "code with the highest cost of transport", "kind": "argmax", "metric": "CoT",
     "paper": "000S", "section": "4",
     "wording": "Cost of transport is highest when none of the nonlinearities are present"},
    {"key": "CoT_all", "quantity": "CoT(000S) / CoT(VLWσ)", "kind": "ratio", "metric": "CoT",
     "codes": ("000S", "VLWσ"), "paper": 6.0, "paper_text": "almost 6", "section": "4",
     "wording": "and can decrease by almost six times when all of the nonlinearities are included (Fig. 10)"},
    {"key": "CoT_V", "quantity": "CoT without / with velocity dependence (pairs differing only in V)",
     "kind": "pairs_V", "metric": "CoT", "paper": (2.0, 3.0), "section": "3.5",
     "wording": "swimmers without velocity dependence tended to use 2–3 times more energy than those with "
                "velocity dependence (Fig. 10)"},
    {"key": "CP_max", "quantity": "code with the highest power coefficient C_P", "kind": "argmax", "metric": "CP",
     "paper": "VL00", "section": "3.4", "wording": "Of all the simulations, VL00 uses the most power relative to drag"},
    {"key": "CP_WDD", "quantity": "C_P(VL00) / C_P(VLW0)", "kind": "ratio", "metric": "CP",
     "codes": ("VL00", "VLW0"), "paper": 6.0, "paper_text": "almost 6", "section": "3.4",
     "wording": "adding WDD (simulation VLW0) reduces the power almost 6 times"},
    {"key": "CoT_sigma", "quantity": "CoT(…σ) / CoT(…S) (pairs differing only in the spring)",
     "kind": "pairs_sigma", "metric": "CoT", "paper": 1.0, "paper_text": "≈ 1 (little effect)",
     "section": "3.1",
     "wording": "Calcium-dependent changes in stiffness have relatively little effect on the swimming "
                "kinematics or the energetics"},
]


def claim_pairs(p):
    """The pairs of codes (a, b) whose ratio metric(a)/metric(b) a claim of :data:`PAPER`
    compares: for kind "ratio" its two codes; "pairs_V" every pair of the 24 that differs only in
    the velocity dependence (without, with); "pairs_sigma" every pair that differs only in the
    series spring (σ, S); [] for the other kinds."""
    kind = p.get("kind")
    if kind == "ratio":
        return [tuple(p["codes"])]
    if kind == "pairs_V":
        return [(c, "V" + c[1:]) for c in ALL if c[0] == "0"]
    if kind == "pairs_sigma":
        return [(c, c[:3] + "S") for c in ALL if c[3] == "σ"]
    return []


run_path = code_dir   # the run folder of a code under the data root (lampreyib.store)


def available(root=None):
    """The codes (canonical spelling) with a finished run (run.h5) under the data root."""
    return [c for c in ALL if os.path.exists(os.path.join(run_path(c, root), "run.h5"))]


def analyze_all(root=None, omega=0.2, codes=None):
    """{code: analyze() dict} for every stored code (or those of ``codes``), and {code: error}
    for runs that exist but cannot be analysed."""
    res, err = {}, {}
    for c in (codes or available(root)):
        c = parse_code(c).name
        try:
            res[c] = analyze(run_path(c, root), omega=omega)
        except (LampreyError, OSError, KeyError) as exc:
            err[c] = str(exc)
    return res, err


def _group_codes(group):
    if group == STIFF:
        return [c for c in ALL if parse_code(c).spring != SPRING_SOFT]
    if group == SOFT:
        return [c for c in ALL if parse_code(c).spring == SPRING_SOFT]
    return [parse_code(group).name]


def _missing(codes, have):
    miss = [c for c in codes if c not in have]
    return miss


def _lead(c1, c2, at, root):
    """x-distance (L) by which c1's centre of mass is ahead of c2's at time ``at``, along c1's
    mean swimming direction (both start straight at the same place)."""
    from .store import Run
    out = []
    for c in (c1, c2):
        r = Run(run_path(c, root))
        e = r["energy"]
        if e["t"][-1] < at - 1e-9:
            return None, f"the run of {c} ends at t = {e['t'][-1]:.3g} s, before {at:g} s"
        com = np.column_stack([np.interp(at, e["t"], e["com"][:, k]) for k in range(2)])[0]
        out.append((com - e["com"][0], r.metadata["length"]))
    (d1, L), (d2, _) = out
    n = d1 / max(np.hypot(*d1), 1e-300)
    return float(np.dot(d1 - d2, n) / L), "distance along 000S's displacement"


def _fmt(x):
    if x is None:
        return "—"
    if isinstance(x, str):
        return x
    if isinstance(x, tuple):
        return "–".join(_fmt(v) for v in x)
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.3g}"


def note_parts(*notes):
    """The distinct parts of one or more notes, in order of first appearance: each note split
    at "; " (the separator :func:`table` joins its parts with), stripped, empty parts dropped."""
    out = []
    for n in notes:
        for part in (n or "").split("; "):
            part = part.strip()
            if part and part not in out:
                out.append(part)
    return out


def join_notes(*notes):
    """One note from several: each distinct part once, joined by "; " (:func:`note_parts`)."""
    return "; ".join(note_parts(*notes))


def _cell(x):
    """Text for one cell of a markdown table: on one line, with its "|" escaped."""
    return " ".join(str(x).split()).replace("|", "\\|")


def _md_table(header, rows):
    """A markdown table: the header, a separator with one column per header cell, and the
    rows, each of as many cells as the header."""
    n = len(header)
    out = ["| " + " | ".join(_cell(h) for h in header) + " |", "|" + "---|" * n]
    for r in rows:
        if len(r) != n:
            raise ValueError(f"markdown table: a row of {len(r)} cells under {n} headers")
        out.append("| " + " | ".join(_cell(c) for c in r) + " |")
    return "\n".join(out) + "\n"


def table(root=None, results=None, given=None):
    """Rows {quantity, paper, paper_text, ours, note, section, wording, key} for every entry of PAPER.

    ``results`` (optional) is a ready {code: analyze() dict}; otherwise every stored run under
    the data root (``root``, $LAMPREYIB_DATA or figures/data/paper) is analysed. ``given``
    (optional) is {key: (ours, note)} for entries computed elsewhere, e.g. the lead of one
    swimmer over another from sets of runs that are not one run per code under a root.
    """
    given = given or {}
    if results is None:
        results, errors = analyze_all(root)
    else:
        errors = {}
    have = set(results)
    mismatch = {c: r["code"] for c, r in results.items() if parse_code(r["code"]).name != c}
    rows = []
    for p in PAPER:
        kind = p.get("kind", "group")
        ours, note = None, ""
        if p["key"] in given:
            ours, note = given[p["key"]]
        elif kind == "group":
            codes = _group_codes(p["group"])
            got = [c for c in codes if c in have]
            if not got:
                note = f"no stored run of {', '.join(codes) if len(codes) < 4 else 'these codes'}"
            else:
                vals = np.array([results[c][p["metric"]] for c in got], float)
                if p.get("amplitude") == "half":
                    vals = vals / 2
                ours = float(np.mean(vals))
                if len(got) > 1:
                    note = f"mean of {len(got)} of {len(codes)} codes (range {_fmt(vals.min())}–{_fmt(vals.max())})"
                if p.get("amplitude"):
                    note = join_notes(note, AMPLITUDE_NOTE)
        elif kind == "ratio":
            a, b = p["codes"]
            miss = _missing([a, b], have)
            if miss:
                note = f"no stored run of {', '.join(miss)}"
            else:
                ours = float(results[a][p["metric"]] / results[b][p["metric"]])
                note = f"{p['metric']}({a}) = {_fmt(results[a][p['metric']])}, {p['metric']}({b}) = {_fmt(results[b][p['metric']])}"
        elif kind in ("pairs_V", "pairs_sigma"):
            pairs = claim_pairs(p)
            got = [(a, b) for a, b in pairs if a in have and b in have]
            if not got:
                note = f"no pair of stored runs ({len(pairs)} possible)"
            else:
                r = np.array([results[a][p["metric"]] / results[b][p["metric"]] for a, b in got])
                ours = float(np.median(r))
                note = f"median of {len(got)} of {len(pairs)} pairs (range {_fmt(r.min())}–{_fmt(r.max())})"
        elif kind == "argmax":
            if not have:
                note = "no stored runs"
            else:
                # in the paper's order of the codes, so that a tie (000S, 000σ and 0000 are one
                # swimmer under the model's equations) gives the same answer in every process
                ordered = [c for c in ALL if c in have]
                ours = max(ordered, key=lambda c: results[c][p["metric"]])
                ties = [c for c in ordered if results[c][p["metric"]] == results[ours][p["metric"]]]
                note = (f"{p['metric']} = {_fmt(results[ours][p['metric']])}"
                        + (f" (tied: {' = '.join(ties)})" if len(ties) > 1 else "")
                        + f"; {len(have)} of {len(ALL)} codes stored")
                if len(have) < len(ALL):
                    note += " (the maximum of those present only)"
        elif kind == "lead":
            a, b = p["codes"]
            miss = _missing([a, b], have)
            if miss:
                note = f"no stored run of {', '.join(miss)}"
            else:
                ours, note = _lead(a, b, p["at"], root)
        involved = (_group_codes(p["group"]) if kind == "group" else list(p.get("codes", ()))) \
            if kind in ("group", "ratio", "lead") else sorted(have)
        bad = [f"{c} (config says {mismatch[c]})" for c in involved if c in mismatch]
        if bad:
            note = join_notes(note, "run folder and configured code differ: " + ", ".join(bad))
        errs = [f"{c}: {errors[c]}" for c in involved if c in errors]
        if errs:
            note = join_notes(note, "could not analyse " + ", ".join(errs))
        rows.append({"key": p["key"], "quantity": p["quantity"], "paper": p["paper"],
                     "paper_text": p.get("paper_text", _fmt(p["paper"])), "ours": ours, "note": join_notes(note),
                     "section": p["section"], "wording": p["wording"]})
    return rows


def _set_notes(notes, names):
    """One cell's note from the notes of several sets of the same row (``notes[i]`` of the set
    named ``names[i]``): each distinct part once; first the parts every set has, then the others,
    each after the names (in italics) of the sets that have it."""
    parts = note_parts(*notes)
    if len(notes) < 2:
        return "; ".join(parts)
    have = [set(note_parts(n)) for n in notes]
    common, labelled = [], {}
    for part in parts:
        who = tuple(i for i, h in enumerate(have) if part in h)
        if len(who) == len(notes):
            common.append(part)
        else:
            labelled.setdefault(who, []).append(part)
    return "; ".join(common + ["*" + " and ".join(names[i] for i in who) + "*: " + "; ".join(ps)
                               for who, ps in labelled.items()])


def markdown(rows, second=None, names=("ours", "ours, second set")):
    """The rows as a markdown table (quantity, paper, ours, §, note); with ``second`` (the rows
    of :func:`table` for another set of runs of the same codes, or a list of such tables) a column
    for each set, headed by ``names`` (one name per set, ``rows``' first). The note of a row
    gives each distinct part of the sets' notes once, a part that only some sets have after
    their names. Every line has one cell per column."""
    others = [] if second is None else ([second] if not second or isinstance(second[0], dict) else list(second))
    if len(names) < 1 + len(others):
        raise ValueError(f"markdown: {1 + len(others)} sets of rows, {len(names)} names")
    names = tuple(names[:1 + len(others)])
    by = [{r["key"]: r for r in o} for o in others]
    body = []
    for r in rows:
        rs = [b.get(r["key"], {}) for b in by]
        note = _set_notes([x.get("note", "") for x in [r] + rs], names)
        body.append([r["quantity"], r["paper_text"], *(_fmt(x.get("ours")) for x in [r] + rs), r["section"], note])
    return _md_table(["quantity", "paper", *names, "§", "note"], body)


#: The headline rows of the first page: (label, key of the stiff and σ springs' row, key of the
#: soft spring's row) of :data:`PAPER`; the amplitude against our half excursion (see
#: the module's docstring)
HEADLINE_GROUPS = (("swimming speed U (L/s)", "U_stiff", "U_soft"),
                   ("tail-beat amplitude A (L; ours: half the peak-to-peak excursion)", "A2_stiff", "A2_soft"),
                   ("Strouhal number St", "St_stiff", "St_soft"),
                   ("body wavelength λ (L)", "lam_stiff", "lam_soft"),
                   ("neuromechanical phase lag", "lag_stiff", "lag_soft"))
#: the headline ratios of the cost of transport: keys of :data:`PAPER`
HEADLINE_RATIOS = ("CoT_all", "CoT_V", "CoT_sigma")


def headline_markdown(rows):
    """The headline numbers of the paper against ours, from the rows of :func:`table`, as two
    markdown tables: the kinematics of the two spring groups (:data:`HEADLINE_GROUPS`; paper and
    ours for each group) and the ratios of the cost of transport (:data:`HEADLINE_RATIOS`; paper,
    ours and how ours is made)."""
    by = {r["key"]: r for r in rows}
    kin = [[label, by[a]["paper_text"], _fmt(by[a]["ours"]), by[b]["paper_text"], _fmt(by[b]["ours"])]
           for label, a, b in HEADLINE_GROUPS]
    cot = [[by[k]["quantity"], by[k]["paper_text"], _fmt(by[k]["ours"]), join_notes(by[k]["note"])]
           for k in HEADLINE_RATIOS]
    return (_md_table(["", "stiff and σ springs: paper", "ours", "soft spring: paper", "ours"], kin) + "\n"
            + _md_table(["cost of transport", "paper", "ours", "ours from"], cot))


#: the quantities compared between two sets of runs of the same codes
REPLICATE_METRICS = ("U_Ls", "A_L", "wavelength_L", "phase_lag", "CoT", "CP", "CoT_win")


def compare_replicates(res_a, res_b, metrics=REPLICATE_METRICS):
    """Two independent sets of runs of the same codes (``{code: analyze() dict}`` each, e.g.
    the study and a replicate whose FFTs differ in round-off): per code the ratio b/a of each
    metric, and per metric the spread over the codes present in both: the median and the
    largest |log(b/a)| written as factors (exp of them, ≥ 1), and the mean log ratio as a
    factor (a systematic difference between the sets). Metrics missing from either set of a
    code are skipped for that code. Returns (rows, summary):
    rows = [{code, metric: (a, b, b/a)}], summary = {metric: {n, median_factor, max_factor,
    max_code, mean_ratio}}."""
    codes = [c for c in ALL if c in res_a and c in res_b]
    rows, logs = [], {m: {} for m in metrics}
    for c in codes:
        r = {"code": c}
        for m in metrics:
            a, b = res_a[c].get(m), res_b[c].get(m)
            if a is None or b is None or not (np.isfinite(a) and np.isfinite(b)) or a == 0:
                continue
            r[m] = (float(a), float(b), float(b / a))
            if a > 0 and b > 0:
                logs[m][c] = float(np.log(b / a))
        rows.append(r)
    summary = {}
    for m, d in logs.items():
        if not d:
            continue
        v = np.array(list(d.values()))
        worst = max(d, key=lambda k: abs(d[k]))
        summary[m] = {"n": int(v.size), "median_factor": float(np.exp(np.median(np.abs(v)))),
                      "max_factor": float(np.exp(np.abs(v).max())), "max_code": worst,
                      "mean_ratio": float(np.exp(v.mean()))}
    return rows, summary


def rank_agreement(res_a, res_b, metric):
    """Spearman rank correlation of `metric` over the codes in both sets, and n."""
    from scipy.stats import spearmanr

    codes = [c for c in ALL if c in res_a and c in res_b and metric in res_a[c] and metric in res_b[c]]
    if len(codes) < 3:
        return None, len(codes)
    rho = spearmanr([res_a[c][metric] for c in codes], [res_b[c][metric] for c in codes]).statistic
    return float(rho), len(codes)


def separation(run_a, run_b, from_start=False):
    """How two runs of the same swimmer drift apart: the times of run a's energy samples (up
    to the shorter run's end) and the distance between the two centres of mass there (same
    units as the runs, cm). With ``from_start`` the distance between their displacements
    from their own starting points (for runs that start at different places, e.g. on domains
    of different size). Runs: paths or :class:`lampreyib.store.Run`."""
    from .store import Run

    ea = (run_a if isinstance(run_a, Run) else Run(run_a))["energy"]
    eb = (run_b if isinstance(run_b, Run) else Run(run_b))["energy"]
    ta, tb = np.asarray(ea["t"]), np.asarray(eb["t"])
    t = ta[ta <= tb[-1] + 1e-9]
    ca, cb = np.asarray(ea["com"])[: t.size], np.asarray(eb["com"])
    if from_start:
        ca, cb = ca - ca[0], cb - cb[0]
    cbi = np.column_stack([np.interp(t, tb, cb[:, 0]), np.interp(t, tb, cb[:, 1])])
    return t, np.hypot(*(ca - cbi).T)


def largest_turn(run, every=1.0):
    """The largest change of the swimming direction (degrees) of any later interval against the
    direction over the second interval (1–2 s with ``every`` = 1), from :func:`headings`; NaN
    for a run with fewer than three intervals."""
    _, a = headings(run, every=every)
    return float(np.abs(a[2:] - a[1]).max()) if a.size > 2 else float("nan")


def _interval_displacements(run, every, t_end=None):
    """The centre of mass's displacement over successive intervals of ``every`` seconds up to
    ``t_end`` (default: the run's end), each between the energy samples nearest its ends:
    (interval starts, displacements (n, 2), durations)."""
    from .store import Run

    e = (run if isinstance(run, Run) else Run(run))["energy"]
    t, com = np.asarray(e["t"]), np.asarray(e["com"])
    t_end = float(t[-1]) if t_end is None else min(float(t_end), float(t[-1]))
    starts = np.arange(0.0, t_end - every + 1e-9, every)
    i = np.array([int(np.argmin(np.abs(t - t0))) for t0 in starts], dtype=int)
    j = np.array([int(np.argmin(np.abs(t - t0 - every))) for t0 in starts], dtype=int)
    return starts, (com[j] - com[i]).reshape(-1, 2), t[j] - t[i]


def window_means(run, width=0.5, t_end=None, name="muscle_power"):
    """The mean of the energy series ``name`` (default the muscles' power, erg/s) over
    successive windows [a, a + width) from 0 up to ``t_end`` (default: the run's end; a last
    window that would hold less than half its width is left out): (window starts, means).
    The book flags a run as numerically unstable by the lowest half-second mean of the muscle
    power (a free swimmer's muscles cannot absorb energy on average)."""
    from .store import Run

    e = (run if isinstance(run, Run) else Run(run))["energy"]
    t, y = np.asarray(e["t"]), np.asarray(e[name])
    t_end = float(t[-1]) if t_end is None else float(t_end)
    starts = np.arange(0.0, t_end - 0.5 * width, width)
    return starts, np.array([y[(t >= a) & (t < a + width)].mean() for a in starts])


def interval_speeds(run, every=1.0, t_end=None):
    """The mean speed of the centre of mass over successive intervals of ``every`` seconds up
    to ``t_end`` (default: the run's end): (interval starts, speeds; run units, cm/s), each
    the straight-line distance between its end points over its duration."""
    starts, d, dur = _interval_displacements(run, every, t_end)
    return starts, np.hypot(d[:, 0], d[:, 1]) / dur


def growth_rate(t, d, lo=1e-8, hi=1e-3):
    """The exponential growth rate (1/s) of a separation d(t): the least-squares slope of
    log d over the samples with lo ≤ d ≤ hi (from the first time d reaches lo to the first
    time it reaches hi), and that time span. None if fewer than 5 samples qualify."""
    t, d = np.asarray(t, float), np.asarray(d, float)
    above_lo = np.flatnonzero(d >= lo)
    above_hi = np.flatnonzero(d >= hi)
    if above_lo.size == 0:
        return None, None
    i0 = above_lo[0]
    i1 = above_hi[0] if above_hi.size else d.size - 1
    sel = np.arange(i0, i1 + 1)
    sel = sel[d[sel] > 0]
    if sel.size < 5:
        return None, None
    slope = np.polyfit(t[sel], np.log(d[sel]), 1)[0]
    return float(slope), (float(t[sel[0]]), float(t[sel[-1]]))


def headings(run, every=1.0):
    """The swimming direction over successive intervals of ``every`` seconds: (interval starts,
    angles in degrees of the centre of mass's displacement, measured from −x, the direction
    the swimmer starts out in, counter-clockwise; unwrapped)."""
    starts, d, _ = _interval_displacements(run, every)
    return starts, np.degrees(np.unwrap(np.arctan2(-d[:, 1], -d[:, 0])))


def link_alternation(L, side, s):
    """How strongly neighbouring lateral links alternate in length: for each row of L
    ((n_t, n_seg) or (n_seg,), segment lengths over L0), the larger over the two sides of
    rms(Δ²L)/4, with Δ² the second difference along the side (links ordered by arclength s).
    An alternating pattern ±δ gives δ; a smooth length profile gives nearly 0 (a sine of
    wavelength λ segments and amplitude a gives a·(2 sin(π/λ))²/(4√2))."""
    L = np.asarray(L, dtype=float)
    one = L.ndim == 1
    L = np.atleast_2d(L)
    side, s = np.asarray(side), np.asarray(s, dtype=float)
    if L.shape[1] != side.size or side.size != s.size:
        raise LampreyError(f"link_alternation: L has {L.shape[1]} segments, side {side.size}, s {s.size}")
    out = np.zeros(L.shape[0])
    for sd in np.unique(side):
        idx = np.flatnonzero(side == sd)
        if idx.size < 3:
            continue
        idx = idx[np.argsort(s[idx], kind="stable")]
        d2 = np.diff(L[:, idx], n=2, axis=1)
        out = np.maximum(out, np.sqrt(np.mean(d2 * d2, axis=1)) / 4.0)
    return out[0] if one else out

"""The reproduction table: every claim of PAPER has a row, ours is computed from the stored
runs (finite where they exist, None where they are missing), ratios come from the data."""
import math
import os
import re

import numpy as np
import pytest

from lampreyib import reproduction as R
from lampreyib.analysis import analyze
from lampreyib.errors import LampreyError

ROOT = os.environ.get("LAMPREYIB_DATA", os.path.join(os.path.dirname(__file__), "..", "figures", "data", "paper"))


def _have():
    return R.available(ROOT) if os.path.isdir(ROOT) else []


needs_runs = pytest.mark.skipif(not _have(), reason=f"no stored swimmer runs under {ROOT} "
                                                    "(set LAMPREYIB_DATA to a folder of runs, e.g. /tmp/dev/sample)")


def test_paper_entries_are_complete():
    keys = [p["key"] for p in R.PAPER]
    assert len(keys) == len(set(keys))
    for p in R.PAPER:
        assert p["wording"] and p["section"] and p["quantity"]
        assert p["paper"] is not None


def test_empty_root_gives_no_numbers(tmp_path):
    rows = R.table(root=str(tmp_path))
    assert len(rows) == len(R.PAPER)
    for r in rows:
        assert r["ours"] is None, r
        assert r["note"], r


def test_given_rows_replace_what_would_be_read(tmp_path):
    """An entry given by the caller (e.g. the lead of 000S over VLWσ from ensembles, whose
    members are not one run per code under a root) is taken as given: its run is not read,
    and the other rows are computed from the results as usual."""
    base = {m: 1.0 for m in ("A_L", "Re", "St", "wave_speed_Ls", "wavelength_L", "phase_lag", "CP")}
    fake = {c: {**base, "code": c, "U_Ls": u, "CoT": k} for c, u, k in (("000S", 0.2, 6.0), ("VLWσ", 0.4, 2.0))}
    rows = {r["key"]: r for r in R.table(root=str(tmp_path), results=fake, given={"lead_6s": (0.25, "given")})}
    assert rows["lead_6s"]["ours"] == 0.25 and rows["lead_6s"]["note"] == "given"
    assert rows["CoT_all"]["ours"] == pytest.approx(3.0, rel=1e-15)
    assert rows["U_000S"]["ours"] == 0.2 and rows["U_VLWs"]["ours"] == 0.4
    with pytest.raises(LampreyError, match="not a run directory"):   # without it the lead reads the runs: none
        R.table(root=str(tmp_path), results=fake)


@needs_runs
def test_rows_from_the_stored_runs():
    have = set(_have())
    results = {c: analyze(R.run_path(c, ROOT)) for c in have}
    rows = {r["key"]: r for r in R.table(root=ROOT, results=results)}
    assert set(rows) == {p["key"] for p in R.PAPER}
    stiff = [c for c in have if not c.endswith("0")]
    if stiff:
        u = rows["U_stiff"]["ours"]
        assert math.isfinite(u)
        assert u == pytest.approx(np.mean([results[c]["U_Ls"] for c in stiff]), rel=1e-12)
        # the half-excursion row is exactly half the peak-to-peak one
        assert rows["A2_stiff"]["ours"] == pytest.approx(rows["A_stiff"]["ours"] / 2, rel=1e-12)
    else:
        assert rows["U_stiff"]["ours"] is None
    for key in ("U_000S", "U_VLWs"):
        code = "000S" if key == "U_000S" else "VLWσ"
        if code in have:
            assert math.isfinite(rows[key]["ours"])
        else:
            assert rows[key]["ours"] is None and "no stored run" in rows[key]["note"]
    # the ratio, recomputed independently from the stored energy totals
    if {"000S", "VLWσ"} <= have:
        def cot(code):
            from lampreyib.store import Run
            run = Run(R.run_path(code, ROOT))
            e = run["energy"]
            a = analyze(R.run_path(code, ROOT))
            t0, t1 = a["window_s"]
            i0, i1 = np.argmin(abs(e["t"] - t0)), np.argmin(abs(e["t"] - t1))
            wp = np.sum(e["W_pos"][i1] - e["W_pos"][i0])
            wn = np.sum(e["W_neg"][i1] - e["W_neg"][i0])
            P = (wp + 0.2 * abs(wn)) / (e["t"][i1] - e["t"][i0])
            U = a["U_Ls"] * run.metadata["length"]
            return P / (U * run.metadata["mass"])
        assert rows["CoT_all"]["ours"] == pytest.approx(cot("000S") / cot("VLWσ"), rel=1e-9)
    else:
        assert rows["CoT_all"]["ours"] is None
    assert rows["CoT_max"]["ours"] in have
    md = R.markdown(list(rows.values()))
    assert md.count("\n") == len(R.PAPER) + 2


def test_compare_replicates_known_answer():
    """Set b is set a with U scaled by 2 for one code and by 1/1.5 for another: the factors
    are 2 (largest, that code) and the median of |log| over the codes; CoT equal everywhere."""
    from lampreyib.codes import ALL

    a = {c: {"U_Ls": 0.1 + 0.01 * i, "CoT": 1.0 + i} for i, c in enumerate(ALL)}
    b = {c: dict(v) for c, v in a.items()}
    b["VLWσ"]["U_Ls"] *= 2.0
    b["000S"]["U_Ls"] /= 1.5
    del b["0000"]
    rows, s = R.compare_replicates(a, b, metrics=("U_Ls", "CoT"))
    assert len(rows) == 23
    assert s["U_Ls"]["n"] == 23 and s["U_Ls"]["max_code"] == "VLWσ"
    assert abs(s["U_Ls"]["max_factor"] - 2.0) < 1e-12
    assert abs(s["U_Ls"]["median_factor"] - 1.0) < 1e-12        # 21 of 23 unchanged
    assert abs(s["U_Ls"]["mean_ratio"] - np.exp((np.log(2) - np.log(1.5)) / 23)) < 1e-12
    assert s["CoT"]["max_factor"] == 1.0
    rho, n = R.rank_agreement(a, b, "CoT")
    assert n == 23 and abs(rho - 1.0) < 1e-12


def test_growth_rate_of_a_synthetic_separation():
    """d(t) = 1e-12 e^{5t}, saturating at 1: the fitted rate is 5/s (to 1e-9) over the span
    where 1e-8 ≤ d ≤ 1e-3; a separation that never reaches lo gives None."""
    t = np.linspace(0, 10, 1001)
    d = np.minimum(1e-12 * np.exp(5.0 * t), 1.0)
    rate, span = R.growth_rate(t, d)
    assert abs(rate - 5.0) < 1e-9
    assert abs(span[0] - np.log(1e4) / 5) < 0.011 and abs(span[1] - np.log(1e9) / 5) < 0.011
    assert R.growth_rate(t, np.full_like(t, 1e-10)) == (None, None)


@needs_runs
def test_separation_of_a_run_from_itself_is_zero():
    c = _have()[0]
    t, d = R.separation(R.run_path(c, ROOT), R.run_path(c, ROOT))
    assert t.size > 10 and np.all(d == 0)


def test_headings_of_a_circle(tmp_path):
    """A centre of mass moving along −x for 2 s, then on a circle (one turn in 8 s): the
    per-second directions are 0° and then grow by 45° a second."""
    from lampreyib import store

    t = np.linspace(0, 10, 1001)
    R0, w = 5.0, 2 * np.pi / 8.0
    phi = np.where(t < 2, 0.0, w * (t - 2))
    x = np.where(t < 2, -t, -2 - R0 * np.sin(phi))
    y = np.where(t < 2, 0.0, -R0 * (1 - np.cos(phi)))
    store.write_h5(tmp_path / store.RUN_FILE, {"energy": {"t": t, "com": np.column_stack([x, y])}},
                   {"config": {}, "provenance": {}, "metadata": {}})
    s, a = R.headings(store.Run(tmp_path))
    assert np.allclose(s, np.arange(10.0))
    assert np.allclose(a[:2], 0.0, atol=1e-9)
    np.testing.assert_allclose(np.diff(a[2:]), 45.0, atol=1e-6)
    assert abs(a[2] - 22.5) < 1e-6
    # the largest turn against the 1–2 s direction: the last second's, 22.5 + 7 · 45 degrees
    assert abs(R.largest_turn(store.Run(tmp_path)) - (22.5 + 7 * 45.0)) < 1e-6


def test_markdown_with_two_sets():
    rows = [{"key": "k", "quantity": "q", "paper_text": "0.5", "ours": 0.25, "section": "3.5", "note": ""}]
    two = [dict(rows[0], ours=0.125, note="n")]
    md = R.markdown(rows, two, names=("first", "second"))
    head, _, line = md.strip().splitlines()
    assert "| first | second |" in head and "| 0.25 | 0.125 |" in line and line.endswith("| *second*: n |")
    assert "| ours |" in R.markdown(rows).splitlines()[0]
    # three sets: a column each, in order, and every set's note, after the name of its set
    three = [dict(rows[0], ours=0.5, note="m")]
    head, _, line = R.markdown(rows, [two, three], names=("a", "b", "c")).strip().splitlines()
    assert "| a | b | c |" in head and "| 0.25 | 0.125 | 0.5 |" in line and line.endswith("| *b*: n; *c*: m |")
    with pytest.raises(ValueError, match="names"):
        R.markdown(rows, [two, three], names=("a", "b"))


def _cells(line):
    """The cells of one line of a markdown table (an escaped "\\|" stays inside its cell)."""
    line = line.strip()
    assert line.startswith("|") and line.endswith("|") and not line.endswith("\\|"), line
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line[1:-1])]


def _parse(md):
    """A markdown table as (header, separator, rows) of cells; exactly one table, nothing else."""
    lines = md.strip().splitlines()
    assert len(lines) >= 2, md
    return _cells(lines[0]), _cells(lines[1]), [_cells(x) for x in lines[2:]]


def _rendered_tables(md):
    """The tables markdown-it (the parser of MyST, which the book uses) makes of ``md``:
    [(header cells, [row cells])], and the text it left outside tables."""
    from markdown_it import MarkdownIt

    tokens = MarkdownIt("commonmark").enable("table").parse(md)
    tables, outside, depth = [], [], 0
    for t in tokens:
        if t.type == "table_open":
            tables.append(([], []))
            depth += 1
        elif t.type == "table_close":
            depth -= 1
        elif t.type == "tr_open" and depth:
            row = []
        elif t.type == "tr_close" and depth:
            (tables[-1][0].extend(row) if not tables[-1][0] else tables[-1][1].append(row))
        elif t.type == "inline":
            (row.append(t.content) if depth else outside.append(t.content))
    return tables, outside


def _fake_results(scale=1.0):
    """analyze()-like results for every code: numbers that differ between codes (so that the
    group rows have ranges), scaled by ``scale`` (a second set whose ranges differ)."""
    from lampreyib.codes import ALL

    keys = ("U_Ls", "A_L", "Re", "St", "wave_speed_Ls", "wavelength_L", "phase_lag", "CoT", "CP")
    return {c: {"code": c, **{k: scale * (1.0 + 0.1 * i + 0.01 * j) for j, k in enumerate(keys)}}
            for i, c in enumerate(ALL)}


def _sets(n):
    return [R.table(results=_fake_results(1.0 + 0.5 * k), given={"lead_6s": (0.1 * k, f"lead of set {k}")})
            for k in range(n)]


@pytest.mark.parametrize("nsets", [1, 2, 4])
def test_markdown_is_a_table_with_every_note_once(nsets):
    """The reproduction table, with one to four sets of runs: header, separator and every row
    have as many cells as there are columns, the separator is all dashes, a markdown parser
    makes one table of it with a row per entry of PAPER (nothing left as text), and no part of
    a note appears twice in its cell (the amplitude note, the same in every set, once)."""
    sets = _sets(nsets)
    names = ("ours", "second", "third", "fourth")[:nsets]
    md = R.markdown(sets[0], sets[1:] or None, names=names)
    head, sep, body = _parse(md)
    assert head == ["quantity", "paper", *names, "§", "note"]
    assert len(sep) == len(head) and all(re.fullmatch(r":?-{3,}:?", c) for c in sep), sep
    assert len(body) == len(R.PAPER)
    for row in body:
        assert len(row) == len(head), row
        parts = [p.strip() for p in row[-1].split("; ") if p.strip()]
        assert len(parts) == len(set(parts)), row[-1]
    tables, outside = _rendered_tables(md)
    assert outside == [] and len(tables) == 1
    assert tables[0][0] == head and len(tables[0][1]) == len(R.PAPER)
    amp = [row for row in body if row[0].startswith("tail-beat amplitude")]
    assert amp and all(row[-1].count("paper defines A peak to peak") == 1 for row in amp)
    if nsets > 1:   # the ranges differ between the sets: each is there, after its set's name
        u = next(row for row in body if row[0].startswith("swimming speed U (L/s), stiff"))
        assert all(f"*{n}*: mean of 16 of 16 codes" in u[-1] for n in names), u[-1]


def test_table_notes_have_each_part_once(tmp_path):
    """A note given twice over (and a run folder whose configured code differs, noted once per
    row) comes out of table() with each part once."""
    res = _fake_results()
    res["VLWσ"] = dict(res["VLWσ"], code="VLWS")
    rows = {r["key"]: r for r in R.table(results=res, given={"lead_6s": (0.1, "given; given; other")})}
    assert rows["lead_6s"]["note"].startswith("given; other; ")
    for r in rows.values():
        parts = R.note_parts(r["note"])
        assert r["note"] == "; ".join(parts) and len(parts) == len(set(parts)), r["note"]
    assert rows["U_VLWs"]["note"].count("run folder and configured code differ") == 1


def test_markdown_cells_keep_a_bar_and_a_line_break_inside():
    rows = [{"key": "k", "quantity": "q | r", "paper_text": "0.5", "ours": 0.25, "section": "3.5",
             "note": "one\ntwo | three"}]
    head, sep, body = _parse(R.markdown(rows))
    assert len(body) == 1 and len(body[0]) == len(head) == len(sep)
    assert body[0][0] == "q | r" and body[0][-1] == "one two | three"
    tables, outside = _rendered_tables(R.markdown(rows))
    assert outside == [] and tables[0][1][0][0] == "q | r"


def test_headline_markdown():
    """The first page's headline: two tables (the kinematics of the two spring groups, the
    ratios of the cost of transport), every line as wide as its header, the numbers those of
    table()'s rows, in order; missing runs give "—"."""
    rows = R.table(results=_fake_results(), given={"lead_6s": (0.1, "given")})
    by = {r["key"]: r for r in rows}
    md = R.headline_markdown(rows)
    tables, outside = _rendered_tables(md)
    assert outside == [] and len(tables) == 2
    (kh, kb), (ch, cb) = tables
    assert len(kb) == len(R.HEADLINE_GROUPS) and len(cb) == len(R.HEADLINE_RATIOS)
    assert all(len(r) == len(kh) == 5 for r in kb) and all(len(r) == len(ch) == 4 for r in cb)
    for (label, a, b), r in zip(R.HEADLINE_GROUPS, kb):
        assert r == [label, by[a]["paper_text"], R._fmt(by[a]["ours"]), by[b]["paper_text"], R._fmt(by[b]["ours"])]
    for k, r in zip(R.HEADLINE_RATIOS, cb):
        assert r[1:3] == [by[k]["paper_text"], R._fmt(by[k]["ours"])]
    assert [r[0] for r in kb][:2] == ["swimming speed U (L/s)",
                                      "tail-beat amplitude A (L; ours: half the peak-to-peak excursion)"]
    empty = R.headline_markdown(R.table(results={}, given={"lead_6s": (None, "none")}))
    tables, _ = _rendered_tables(empty)
    assert all(c == "—" for r in tables[0][1] for c in (r[2], r[4]))


def test_interval_speeds_and_separation_from_start(tmp_path):
    """Run a: the centre of mass moves along −x at 2 cm/s for 1 s, then at 3 cm/s. Run b
    starts 7 cm away and moves the same way but 1% faster. Per-second speeds of a are 2, 3, 3;
    the separation from the start is 1% of the distance travelled, the plain one adds the 7 cm."""
    from lampreyib import store

    t = np.linspace(0, 3, 301)
    x = -np.where(t < 1, 2 * t, 2 + 3 * (t - 1))
    for name, x0, f in (("a", 0.0, 1.0), ("b", 7.0, 1.01)):
        (tmp_path / name).mkdir()
        store.write_h5(tmp_path / name / store.RUN_FILE,
                       {"energy": {"t": t, "com": np.column_stack([x0 + f * x, np.zeros_like(t)])}},
                       {"config": {}, "provenance": {}, "metadata": {}})
    s, v = R.interval_speeds(store.Run(tmp_path / "a"))
    assert np.allclose(s, [0, 1, 2]) and np.allclose(v, [2, 3, 3], atol=1e-12)
    s, v = R.interval_speeds(store.Run(tmp_path / "a"), every=0.5, t_end=1.0)
    assert np.allclose(s, [0, 0.5]) and np.allclose(v, [2, 2])
    _, d = R.separation(tmp_path / "a", tmp_path / "b", from_start=True)
    np.testing.assert_allclose(d, 0.01 * np.abs(x), atol=1e-12)
    _, d = R.separation(tmp_path / "a", tmp_path / "b")
    np.testing.assert_allclose(d, 7.0 + 0.01 * x, atol=1e-12)


def test_link_alternation_known_answers():
    """±δ alternation gives δ (to round-off); a sine of wavelength λ segments gives its closed
    form; the larger side counts; ordering by arclength, not by index."""
    n = 200
    s = np.tile(np.arange(n, dtype=float), 2)
    side = np.repeat([0, 1], n)
    alt = 1.0 + 0.03 * (-1.0) ** np.arange(n)
    smooth = 1.0 + 0.1 * np.sin(2 * np.pi * np.arange(n) / 80.0)
    L = np.concatenate([smooth, alt])
    assert abs(R.link_alternation(L, side, s) - 0.03) < 1e-12
    a_s = R.link_alternation(np.concatenate([smooth, smooth]), side, s)
    expect = 0.1 * (2 * np.sin(np.pi / 80.0)) ** 2 / (4 * np.sqrt(2))
    assert abs(a_s - expect) < 0.02 * expect
    perm = np.random.default_rng(0).permutation(2 * n)
    both = np.vstack([L, np.concatenate([smooth, smooth])])
    np.testing.assert_allclose(R.link_alternation(both[:, perm], side[perm], s[perm]), [0.03, a_s], rtol=1e-12)
    with pytest.raises(Exception, match="segments"):
        R.link_alternation(L[:-1], side, s)


def test_window_means_of_a_known_series(tmp_path):
    """Muscle power sampled at 100 Hz: 1 for t < 1 s, then −2 (t in [0, 2.5]). Half-second
    windows [0, 0.5) … [2, 2.5) give 1, 1, −2, −2, −2 exactly; a t_end of 1.2 s keeps two
    windows (the third would hold under half its width), quarter seconds to 1 s four."""
    from lampreyib import store

    t = np.round(np.arange(0, 251) * 0.01, 10)
    p = np.where(t < 1.0, 1.0, -2.0)
    store.write_h5(tmp_path / store.RUN_FILE, {"energy": {"t": t, "muscle_power": p}},
                   {"config": {}, "provenance": {}, "metadata": {}})
    s, m = R.window_means(tmp_path)
    np.testing.assert_allclose(s, [0, 0.5, 1.0, 1.5, 2.0])
    np.testing.assert_array_equal(m, [1, 1, -2, -2, -2])
    s, m = R.window_means(store.Run(tmp_path), 0.5, t_end=1.2)
    np.testing.assert_allclose(s, [0, 0.5])
    s, m = R.window_means(tmp_path, 0.25, t_end=1.0)
    np.testing.assert_allclose(s, [0, 0.25, 0.5, 0.75])
    np.testing.assert_array_equal(m, [1, 1, 1, 1])

"""The console command: help, the muscle subcommands' JSON, and one-line errors on bad input."""
import json
import os
import subprocess
import sys

import pytest

from lampreyib import muscle as m

PY = [sys.executable, "-m", "lampreyib"]


def run(*args, env=None):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(PY + list(args), capture_output=True, text=True, env=e, timeout=300)


def test_help_lists_subcommands():
    r = run("--help")
    assert r.returncode == 0
    for word in ("muscle", "bench", "validate", "book"):
        assert word in r.stdout
    assert run("muscle", "--help").returncode == 0


def test_fig4_json_keys():
    r = run("muscle", "fig4", "--json", "--dt", "1e-4")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["phases"] == [round(0.1 * i, 1) for i in range(10)]
    assert len(out["model_peak"]) == len(out["model_work"]) == 10
    # the measured data ship with the package, so the table always compares with them
    for k in ("data_peak", "data_work", "rms"):
        assert len(out[k]) == 10
    # the JSON is the library's table, computed the same way
    tab = m.fig4_table(data=m.load_williams(), dt=1e-4)
    assert out["rms"] == pytest.approx(tab["rms"], rel=1e-12)


def test_fig4_without_data_renders_model(tmp_path):
    """With the measured data absent from its default place the figure and table still come
    out, model only, and say so."""
    e = dict(os.environ)
    e.pop("LAMPREYIB_WILLIAMS_DATA", None)
    code = ("import sys, json; from lampreyib import muscle_cli, muscle, cli;"
            "from pathlib import Path; muscle.default_data_path = lambda: Path('/nonexistent/x.csv');"
            f"sys.exit(cli.main(['muscle','fig4','--json','--dt','1e-4','--out',{str(tmp_path / 'f.png')!r}]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["data"] is None and "not found" in out["note"]
    assert "rms" not in out and len(out["model_peak"]) == 10
    assert (tmp_path / "f.png").stat().st_size > 10000


@pytest.mark.parametrize("args,word", [
    (["muscle", "fig4", "--code", "VLX"], "unknown swimmer code"),
    (["muscle", "fig4", "--P0", "-3"], "P0 is negative"),
    (["muscle", "fig4", "--lc0", "nan"], "lc0 is nan"),
    (["muscle", "fig4", "--data", "/nonexistent/data.csv"], "not found"),
    (["muscle", "energetics", "--omega", "-1"], "omega"),
])
def test_bad_input_one_line_error(args, word):
    r = run(*args)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0], r.stderr


def test_data_override_missing_one_line_error(tmp_path):
    """$LAMPREYIB_WILLIAMS_DATA naming no file: a one-line error naming the variable, not the
    packaged data in silence."""
    r = run("muscle", "fig4", "--dt", "1e-4", env={"LAMPREYIB_WILLIAMS_DATA": str(tmp_path / "nope.csv")})
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "LAMPREYIB_WILLIAMS_DATA" in lines[0] and "no such file" in lines[0], r.stderr


def test_malformed_data_file(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,F_phi0.0\n0,1\n")
    r = run("muscle", "fig4", "--data", str(bad))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "malformed" in r.stderr


def test_bench_muscle_json_keys():
    r = run("bench", "muscle", "--json", "--repeat", "1")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert set(out["segment_steps_per_s"]) == {"cython", "numpy"}
    assert out["n_segments"] == 560 and out["ratio"] > 0 and out["fig4_protocol_s"] > 0

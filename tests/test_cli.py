"""The ``superstat series`` command and the file reader behind it (superstat/series_io.py)."""

import json
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from superstat.cli import main
from superstat.inference import chi2_beta_series
from superstat.series_io import load_series


@pytest.fixture(scope="module")
def series():
    u, _ = chi2_beta_series(np.random.default_rng(8), n=3.0, beta0=2.0, n_windows=20,
                            window=200)
    return u


def _csv(path, u, blank=(), nan=()):
    with open(path, "w") as fh:
        fh.write("day,return,volume\n")
        for i, x in enumerate(u):
            cell = "" if i in blank else ("NaN" if i in nan else repr(float(x)))
            fh.write(f"{i},{cell},7\n")


def test_csv_named_and_numbered_column_and_dropped_counts(tmp_path, series):
    """A named column and the same column by number give the same values; 2 blank cells
    and 3 NaN are dropped and counted (deterministic)."""
    p = tmp_path / "s.csv"
    _csv(p, series, blank=(4, 9), nan=(1, 2, 100))
    a = load_series(p, "return")
    b = load_series(p, 2)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.n_read == series.size and a.values.size == series.size - 5
    assert a.dropped == {"blank": 2, "NaN or NA": 3, "infinite": 0}
    assert "dropped 5 (2 blank, 3 NaN or NA)" in a.report()
    keep = np.setdiff1d(np.arange(series.size), [1, 2, 4, 9, 100])
    np.testing.assert_array_equal(a.values, series[keep])


def test_npy_and_text(tmp_path, series):
    u = series.copy()
    u[[3, 5]] = np.nan
    np.save(tmp_path / "s.npy", u)
    r = load_series(tmp_path / "s.npy")
    assert r.dropped["NaN or NA"] == 2 and r.values.size == u.size - 2
    np.save(tmp_path / "two.npy", np.stack([u, 2 * u], axis=1))
    r2 = load_series(tmp_path / "two.npy", 2)
    np.testing.assert_array_equal(r2.values, 2 * r.values)
    with open(tmp_path / "s.txt", "w") as fh:
        fh.write("# a comment\n")
        for x in u:
            fh.write(f"{float(x)!r}  1.0\n")
    r3 = load_series(tmp_path / "s.txt", 1)
    np.testing.assert_array_equal(r3.values, r.values)
    assert r3.dropped["NaN or NA"] == 2


@pytest.mark.parametrize("content, column, words", [
    ("a,b\n1,2\n3,4\n", None, "2 columns .*1: a, 2: b"),
    ("a,b\n1,2\n3,4\n", "c", "not a column"),
    ("a,b\n1,2\n3,4\n", 3, r"column must be in \[1, 2\]"),
    ("a\n1\nxyz\n", None, "line 3: 'xyz'"),
    ("", None, "no data"),
])
def test_reader_refusals(tmp_path, content, column, words):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    with pytest.raises(ValueError, match=words):
        load_series(p, column)


def test_reader_refuses_a_missing_file(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        load_series(tmp_path / "none.csv")


def test_command_end_to_end(tmp_path, series, capsys):
    """The command reads the CSV, reports the dropped values, prints the table, writes the
    JSON and the figures; bad input exits with 2 and the reason (deterministic)."""
    p = tmp_path / "s.csv"
    _csv(p, series, nan=(0, 7))
    out = tmp_path / "o.json"
    rc = main(["series", str(p), "--column", "return", "--json", str(out), "--plot",
               str(tmp_path / "figs"), "--T", "40", "--classes", "chi2"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "dropped 2 (2 NaN or NA)" in text and "n (chi-square class)" in text
    d = json.loads(out.read_text())
    assert d["input"]["dropped"]["NaN or NA"] == 2 and d["n_values"] == series.size - 2
    assert (tmp_path / "figs" / "density.png").exists()
    assert main(["series", str(p)]) == 2
    assert "choose one with column" in capsys.readouterr().err
    short = tmp_path / "short.txt"
    short.write_text("\n".join(str(x) for x in series[:50]))
    assert main(["series", str(short)]) == 2
    assert "too short" in capsys.readouterr().err


@pytest.mark.slow
def test_console_script_is_installed():
    """The entry point of pyproject.toml's [project.scripts] is on the path and answers
    --help with the series subcommand."""
    exe = shutil.which("superstat")
    assert exe is not None
    p = subprocess.run([exe, "series", "--help"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "--column" in p.stdout and "--plot" in p.stdout


@pytest.mark.parametrize("flag, target, words", [
    ("--json", "folder", "is a folder"),
    ("--json", "missing/o.json", "does not exist"),
    ("--plot", "afile", "is a file, not a folder"),
    ("--plot", "afile/figs", "is a file"),
])
def test_output_paths_are_refused_before_the_work(tmp_path, capsys, flag, target, words):
    """A bad --json or --plot exits 2 naming the flag, before the file is even read."""
    (tmp_path / "folder").mkdir()
    (tmp_path / "afile").write_text("x")
    with pytest.raises(SystemExit) as exc:
        main(["series", str(tmp_path / "none.csv"), flag, str(tmp_path / target)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}" in err and words in err


def test_refusals_import_no_numerical_stack(tmp_path):
    """In a fresh interpreter, --help, a bad flag and a malformed CSV are answered without
    importing jax or numpyro (the command checks its flags and file first)."""
    bad = tmp_path / "bad.csv"
    bad.write_text("a\n1\nxyz\n")
    code = textwrap.dedent(f"""
        import sys
        from superstat.cli import main
        for argv in (["--help"], ["series", {str(bad)!r}, "--seed", "-1"],
                     ["series", {str(bad)!r}, "--json", {str(tmp_path)!r}]):
            try:
                main(argv)
            except SystemExit as exc:
                assert exc.code == (0 if argv == ["--help"] else 2), (argv, exc.code)
        assert main(["series", {str(bad)!r}]) == 2
        print("loaded:", sorted(m for m in ("jax", "numpyro", "arviz") if m in sys.modules))
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "line 3: 'xyz'" in p.stderr
    assert p.stdout.strip().splitlines()[-1] == "loaded: []", p.stdout

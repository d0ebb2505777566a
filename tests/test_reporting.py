"""superstat.reporting: argparse validators name the flag and its range; summaries and JSON."""

import json
import os
import subprocess
import sys

import pytest

from superstat.reporting import integer, interval_line, number, parser, print_table, write_json


@pytest.mark.parametrize(
    "make, text, words",
    [
        (lambda: number(0.0, 1.0), "1.5", "in [0, 1], got 1.5"),
        (lambda: number(0.0, 1.0, hi_open=True), "1", "in [0, 1), got 1.0"),
        (lambda: number(0.0, None, lo_open=True), "0", "> 0, got 0.0"),
        (lambda: number(0.0, None, lo_open=True), "nan", "> 0, got nan"),
        (lambda: number(0.0, 1.0), "abc", "got 'abc'"),
        (lambda: integer(1), "0", ">= 1, got 0"),
        (lambda: integer(2, 5), "9", "in [2, 5], got 9"),
        (lambda: integer(1), "1.5", "an integer, got '1.5'"),
    ],
)
def test_bad_flag_names_flag_and_range(make, text, words, capsys):
    p = parser("doc line\n\nmore")
    p.add_argument("--x", type=make())
    with pytest.raises(SystemExit) as exc:
        p.parse_args(["--x", text])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--x" in err and words in err, err


def test_good_flags_pass_through():
    assert number(0.0, 1.0)("0.25") == 0.25
    assert integer(1)("7") == 7
    assert parser("First line.\nSecond.").description == "First line."


def test_interval_line_print_table_and_json(tmp_path, capsys):
    s = {"mean": 2.0, "sd": 0.5, "hdi95": [1.0, 3.0], "r_hat": 1.001, "ess": 812.4}
    assert interval_line(s, 3) == "2.000 [1.000, 3.000] r_hat 1.001 ess 812"
    print_table({"a": 1, "bb": 2}, width=3)
    assert capsys.readouterr().out == "  a: 1\n bb: 2\n"
    write_json(None, s)  # nothing written
    path = tmp_path / "out.json"
    write_json(str(path), s)
    assert json.loads(path.read_text()) == s


def _stderr_of(code, tmp_path):
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}  # a fresh arviz stamp: it would warn
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, env=env)
    assert p.returncode == 0, p.stderr
    return p.stdout, p.stderr


BANNER = "ArviZ is undergoing"


def test_package_import_of_arviz_prints_no_banner(tmp_path):
    """arviz's once-a-day FutureWarning is silenced where the package imports arviz
    (``superstat.inference._arviz.arviz``). The same fresh stamp with a plain
    ``import arviz`` prints the banner (arviz 0.x), so the check can fail: without
    the silencing the first call would print it too."""
    import arviz

    warm = "import warnings; warnings.simplefilter('default'); "
    out, err = _stderr_of(warm + "from superstat.inference._arviz import arviz; az = arviz(); "
                          "import sys; print('arviz' in sys.modules)", tmp_path / "pkg")
    assert out.strip() == "True"  # arviz really was imported
    assert BANNER not in err, err
    if int(arviz.__version__.split(".")[0]) == 0:  # the banner exists in arviz 0.x only
        _, plain = _stderr_of(warm + "import arviz", tmp_path / "plain")
        assert BANNER in plain, plain

"""benchmarks/calibration_timeseries.md: each of its blocks is what the script writes from
the raw results stored beside the page (no measurement rerun)."""

import os
import sys

import pytest

BENCH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "benchmarks")
PAGE = os.path.join(BENCH, "calibration_timeseries.md")


def _body(path, name):
    """The block's lines after its command and machine lines."""
    with open(path) as fh:
        text = fh.read()
    begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
    block = text[text.index(begin):text.index(end)]
    return block.split("\n")[4:-1]


@pytest.mark.parametrize("name, args", [
    ("classes", ["--study", "classes", "--from-json",
                 "calibration_timeseries_classes_a.json",
                 "calibration_timeseries_classes_b.json"]),
    ("width", ["--study", "width", "--width-from-json", "calibration_timeseries_width.json"]),
    ("timeseries", ["--n-from-json", "calibration_timeseries_n.json"]),
    ("straddle", ["--study", "straddle", "--from-json",
                  "calibration_timeseries_straddle.json"]),
])
def test_block_is_rebuilt_from_its_raw_results(capsys, name, args):
    """Rebuilt from the stored json by the script's own code (printed, not written), the
    block's table and notes equal the page's (deterministic)."""
    sys.path.insert(0, BENCH)
    import calibration_timeseries

    args = [os.path.join(BENCH, a) if a.endswith(".json") else a for a in args]
    capsys.readouterr()
    calibration_timeseries.main(args + ["--no-write"])
    printed = capsys.readouterr().out.rstrip("\n").split("\n")
    assert printed == _body(PAGE, name)


def test_every_block_of_the_page_is_rebuilt():
    """No block of the page escapes the rebuild above."""
    import re

    with open(PAGE) as fh:
        names = set(re.findall(r"<!-- BEGIN (.+?) -->", fh.read()))
    assert names == {"classes", "width", "timeseries", "straddle"}

"""Every generated block of benchmarks/*.md is what its script writes from the stored results.

A block lies between ``<!-- BEGIN name -->`` and ``<!-- END name -->``
(benchmarks/_blocks.py). Where the script keeps its raw results beside the
table (a json), the block is rebuilt here from that json by the script's own
render path, without rerunning the measurement, and compared with the file.
Blocks whose script keeps no raw results yet are listed in ``NO_RAW`` with the
reason; a block or a benchmark page that is in neither list fails the test, so
a new table cannot appear unchecked. Pages of other benchmark families
(``OTHERS``) are checked by their own tests.
"""

import glob
import json
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BENCH = os.path.join(ROOT, "benchmarks")
sys.path.insert(0, BENCH)

from _blocks import read_blocks  # noqa: E402

#: pages checked elsewhere (the inference and time-series benchmarks)
OTHERS = {"inference.md", "series.md", "calibration_timeseries.md", "appendix_b.md"}

#: (page, block) rebuilt from stored results by a test below
REBUILT = {("langevin.md", "bench_langevin"), ("calibration.md", "calibration")}

#: (page, block) whose script keeps no raw results yet: the reason
NO_RAW = {
    ("collisions.md", "bench_collisions"):
        "timings only; bench_collisions.py writes the table directly (about 10 min to redo)",
    ("collisions_gpu.md", "bench_collisions_gpu"):
        "needs an accelerator; the block says none was present",
    ("finite_n.md", "finite_n r=0.5"): "finite_n.py keeps no json (hours of simulation)",
    ("finite_n.md", "finite_n r=0"): "finite_n.py keeps no json (hours of simulation)",
    ("finite_n.md", "finite_n r=0.9"): "finite_n.py keeps no json (hours of simulation)",
    ("finite_n_species.md", "finite_n_species"):
        "finite_n_species.json keeps the fitted laws, not the seconds and ensembles of the table",
    ("tail_sweep.md", "tail_sweep"): "tail_sweep.py keeps no json (N up to 1e7, 20 replicas)",
    ("time_to_answer.md", "time_to_answer"): "timings only; time_to_answer.py keeps no json",
}

#: pages with no generated block: the reason (their numbers are not yet between markers)
NO_BLOCK = {
    "README.md": "the index of the benchmark pages",
    "calibration_species.md":
        "calibration_species.py writes the whole page and keeps no json unless --json is given",
    "tradeoff.md": "tradeoff.py writes the whole page and keeps no json",
}


def _read(path):
    with open(path) as fh:
        return fh.read()


def _pages():
    return {os.path.basename(p): _read(p) for p in sorted(glob.glob(os.path.join(BENCH, "*.md")))
            if os.path.basename(p) not in OTHERS}


def test_every_block_is_rebuilt_or_listed():
    """Each block of each page is either rebuilt from stored results below or listed in
    NO_RAW with a reason, and each page without a block is listed in NO_BLOCK; every
    block with a table names the command that wrote it."""
    found = set()
    for page, text in _pages().items():
        blocks = read_blocks(text)
        assert text.count("<!-- BEGIN ") == text.count("<!-- END ") == len(blocks), page
        if not blocks:
            assert page in NO_BLOCK, f"{page} has no generated block and is not listed"
        for name, (cmd, _machine, body) in blocks.items():
            found.add((page, name))
            if "|" in body:  # a table (an empty placeholder block has none)
                assert cmd is not None, f"block {name} of {page} names no command"
    assert found == REBUILT | set(NO_RAW), found ^ (REBUILT | set(NO_RAW))
    assert set(NO_BLOCK) <= set(_pages())


def test_langevin_block_is_rebuilt_from_json():
    """benchmarks/langevin.md's block is exactly what ``bench_langevin.py --from-json
    benchmarks/langevin.json`` writes (the script's render of the stored results)."""
    import bench_langevin

    with open(os.path.join(BENCH, "langevin.json")) as fh:
        stored = json.load(fh)
    text = _read(os.path.join(BENCH, "langevin.md"))
    begin, end = "<!-- BEGIN bench_langevin -->", "<!-- END bench_langevin -->"
    on_file = text[text.index(begin):text.index(end) + len(end)]
    assert bench_langevin.block(stored) == on_file
    assert text.replace(on_file, "").strip() == bench_langevin.TITLE.strip()  # nothing else


@pytest.mark.slow  # recomputes each cell's truth from the planner: about 30 s
def test_calibration_table_is_rebuilt_from_cache():
    """benchmarks/calibration.md's table is what calibration.py writes from its cache
    (calibration_results.json: every replica of every cell), each cell re-summarised
    against the current truth, as the script does."""
    import calibration as cal

    import superstat

    superstat.enable_x64()
    with open(os.path.join(BENCH, "calibration_results.json")) as fh:
        cache = json.load(fh)
    rows = {k: cal._resummarise(k, v) for k, v in cache.items()}
    _cmd, _machine, body = read_blocks(_read(os.path.join(BENCH, "calibration.md")))["calibration"]
    assert cal.table(rows) in body


def test_readme_main_job_table_is_rebuilt_from_json():
    """The README's main-job table is what benchmarks/main_job.py writes from the job's stored
    JSON (benchmarks/main_job.json, written by examples/beck_n3.py --json): exactly."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("main_job", os.path.join(BENCH, "main_job.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = json.loads(_read(os.path.join(BENCH, "main_job.json")))
    readme = _read(os.path.join(ROOT, "README.md"))
    body = read_blocks(readme)["main_job"][2]
    assert body.endswith("\n".join(mod.render(res))), body

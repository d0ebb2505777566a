"""Every generated block of benchmarks/*.md is what its script writes from the stored results.

A block lies between ``<!-- BEGIN name -->`` and ``<!-- END name -->``
(benchmarks/_blocks.py). Where the script keeps its raw results beside the
table (a json), the block is rebuilt here from that json by the script's own
render path, without rerunning the measurement, and compared with the file.
Blocks whose script keeps no raw results are listed in ``NO_RAW`` with the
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

#: pages checked by their own tests: calibration_timeseries.md by
#: tests/inference/test_series_calibration_page.py, appendix_b.md by
#: tests/benchmarks/test_appendix_b.py
OTHERS = {"calibration_timeseries.md", "appendix_b.md"}

#: (page, block) -> (script, stored json): rebuilt from the json by ``script.block``
#: (what ``python benchmarks/<script>.py --from-json <json>`` writes), compared below
FROM_JSON = {
    ("langevin.md", "bench_langevin"): ("bench_langevin", "langevin.json"),
    ("collisions.md", "bench_collisions"): ("bench_collisions", "collisions.json"),
    ("collisions.md", "bench_collisions_default"):
        ("bench_collisions", "collisions_default.json"),
    ("finite_n.md", "finite_n r=0.5"): ("finite_n", "finite_n_r0.5.json"),
    ("finite_n.md", "finite_n r=0"): ("finite_n", "finite_n_r0.json"),
    ("finite_n.md", "finite_n r=0.9"): ("finite_n", "finite_n_r0.9.json"),
    ("finite_n_species.md", "finite_n_species"): ("finite_n_species", "finite_n_species.json"),
    ("tail_sweep.md", "tail_sweep"): ("tail_sweep", "tail_sweep.json"),
    ("time_to_answer.md", "time_to_answer"): ("time_to_answer", "time_to_answer.json"),
    ("calibration_species.md", "calibration_species"):
        ("calibration_species", "calibration_species.json"),
    ("tradeoff.md", "tradeoff"): ("tradeoff", "tradeoff.json"),
    ("species_finite_n_light.md", "species_finite_n_light"):
        ("species_finite_n_light", "species_finite_n_light.json"),
    ("species_replicas.md", "species_replicas"): ("species_replicas", "species_replicas.json"),
    ("inference.md", "bench_inference"): ("bench_inference", "inference_methods.json"),
    ("inference.md", "bench_inference_1e6"): ("bench_inference", "inference_1e6.json"),
    ("series.md", "series"): ("bench_series", "series.json"),
    ("coupling.md", "coupling"): ("coupling", "coupling.json"),
}

#: (page, block) rebuilt from stored results by a test below
REBUILT = set(FROM_JSON) | {("calibration.md", "calibration")}

#: (page, block) whose script keeps no raw results yet: the reason
NO_RAW = {
    ("collisions_gpu.md", "bench_collisions_gpu"):
        "needs an accelerator; the block says none was present",
}

#: pages with no generated block: the reason (their numbers are not yet between markers)
NO_BLOCK = {
    "README.md": "the index of the benchmark pages",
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


def _on_file(page, name):
    """The text of block ``name`` of ``page``, markers included."""
    text = _read(os.path.join(BENCH, page))
    begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
    return text[text.index(begin):text.index(end) + len(end)]


def _stored(name):
    with open(os.path.join(BENCH, name)) as fh:
        return json.load(fh)


@pytest.mark.parametrize("page, name", sorted(FROM_JSON))
def test_block_is_rebuilt_from_json(page, name):
    """Each block of FROM_JSON is exactly what its script writes from its stored json
    (``python benchmarks/<script>.py --from-json benchmarks/<json>``): the raw results
    (every repeat's timing, every replica's or ensemble's estimate) rendered again by
    the script's own code, without rerunning the measurement."""
    import importlib

    script, stored = FROM_JSON[(page, name)]
    mod = importlib.import_module(script)
    assert mod.block(_stored(stored)) == _on_file(page, name)


def test_langevin_page_is_its_block():
    """benchmarks/langevin.md holds its title and its generated block, nothing else."""
    import bench_langevin

    text = _read(os.path.join(BENCH, "langevin.md"))
    on_file = _on_file("langevin.md", "bench_langevin")
    assert text.replace(on_file, "").strip() == bench_langevin.TITLE.strip()  # nothing else


@pytest.mark.parametrize("script, page, stored", [
    ("calibration_species", "calibration_species.md", "calibration_species.json"),
    ("tradeoff", "tradeoff.md", "tradeoff.json"),
])
def test_whole_page_is_its_script_output(script, page, stored):
    """The pages their scripts write whole hold their title and block, nothing else
    (no figure typed beside the generated ones)."""
    import importlib

    mod = importlib.import_module(script)
    assert _read(os.path.join(BENCH, page)) == mod.HEAD + mod.block(_stored(stored)) + "\n"


#: blocks of docs/theory.md -> (script, stored json): rebuilt by ``script.docs_block``
DOCS_FROM_JSON = {
    "species_finite_n_light_summary": ("species_finite_n_light", "species_finite_n_light.json"),
    "species_replicas_summary": ("species_replicas", "species_replicas.json"),
}


def test_theory_blocks_are_rebuilt_from_json():
    """Each generated block of docs/theory.md is exactly what its benchmark script writes
    there from its stored json (``--from-json``), and no block of that file is unlisted."""
    import importlib

    text = _read(os.path.join(ROOT, "docs", "theory.md"))
    assert set(read_blocks(text)) == set(DOCS_FROM_JSON)
    for name, (script, stored) in DOCS_FROM_JSON.items():
        mod = importlib.import_module(script)
        assert mod.DOCS_NAME == name
        begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
        on_file = text[text.index(begin):text.index(end) + len(end)]
        assert mod.docs_block(_stored(stored)) == on_file, name


def test_species_laws_are_the_stored_ones():
    """The finite-N laws stored in finite_n_species.json are those its raw per-ensemble
    excesses give, and calibration_species.md's `fin.N` columns used those same laws."""
    import finite_n_species

    stored = _stored("finite_n_species.json")
    assert stored["laws"] == finite_n_species.laws(stored)
    assert _stored("calibration_species.json")["finite_n_laws"] == stored["laws"]


def test_finite_n_block_is_that_of_its_r():
    """Each finite_n.md block is named by the restitution its stored json ran at."""
    import finite_n

    for (page, name), (script, stored) in FROM_JSON.items():
        if script == "finite_n":
            assert finite_n.name(_stored(stored)) == name, (page, name, stored)


@pytest.mark.slow  # solves the mean-field path twice: about 60 s
def test_species_light_pseudo_true_is_the_planners():
    """The planner's pseudo-true values that species_finite_n_light.md and docs/theory.md
    print (stored by ``species_finite_n_light.py --planner-values``) are what the planner
    computes now at the json's t: a change of the planner's grid makes the page stale."""
    import species_finite_n_light as fl

    import superstat
    from superstat.planning.species_plan import pseudo_true_species

    superstat.enable_x64()
    stored = _stored("species_finite_n_light.json")
    now = pseudo_true_species(fl.scene(), stored["t"], q=fl.Q, refine=True)
    for a, vals in stored["pseudo_true"].items():
        for k, v in vals.items():
            assert now[a][k] == pytest.approx(v, rel=1e-9), (a, k)


@pytest.mark.slow  # recomputes each cell's truth from the planner: about 30 s
def test_calibration_table_is_rebuilt_from_cache():
    """benchmarks/calibration.md's block is what calibration.py writes from its cache
    (calibration_results.json: every replica of every cell), each cell re-summarised
    against the current truth, as the script does: the table, its `inside` verdicts (the
    coverage and the sd ratio of every quantity inside their bands) and the findings
    under it."""
    import calibration as cal

    import superstat

    superstat.enable_x64()
    with open(os.path.join(BENCH, "calibration_results.json")) as fh:
        cache = json.load(fh)
    rows = {k: cal._resummarise(k, v) for k, v in cache.items()}
    _cmd, machine, body = read_blocks(_read(os.path.join(BENCH, "calibration.md")))["calibration"]
    wrote = body.split("this table was written by `", 1)[1].split("`", 1)[0]
    assert cal.block_text(rows, wrote, machine) == _on_file("calibration.md", "calibration")
    assert all(row["inside_band"] == (not cal.outside(row)) for row in rows.values())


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

"""The planner's on-disk values (superstat.planning._memo): stored once, read back
bit-identically, ignored when damaged, and never written when no cache is on."""

import json
import os

import pytest

from superstat import _cache
from superstat.planning import _memo, beck_plan
from superstat.planning import estimands as es

ARGS = (0.5, 40.0, "exact", 0.02, 0.1)


def open_text(path):
    with open(path) as fh:
        return fh.read()


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setattr(_cache, "_VALUES_FOLDER", [str(tmp_path)])
    beck_plan._pseudo_true_cached.cache_clear()
    yield tmp_path
    beck_plan._pseudo_true_cached.cache_clear()


def test_values_are_stored_and_read_back_without_recomputing(folder, monkeypatch):
    direct = es.pseudo_true(ARGS[0], ARGS[1], method=ARGS[2], fraction=ARGS[3], q=ARGS[4])
    first = beck_plan._pseudo_true_cached(*ARGS)
    assert first == direct  # bitwise: the same computation
    path = _memo.memo_path()
    assert os.path.dirname(path) == str(folder) and os.path.isfile(path)
    assert len(json.loads(open_text(path))) == 1

    def refuse(*a, **k):
        raise AssertionError("recomputed a stored value")

    beck_plan._pseudo_true_cached.cache_clear()
    monkeypatch.setattr(es, "pseudo_true", refuse)
    again = beck_plan._pseudo_true_cached(*ARGS)
    assert again == direct and isinstance(again, es.Estimands)
    # a different argument is not served from the file
    with pytest.raises(AssertionError, match="recomputed"):
        beck_plan._pseudo_true_cached(0.5, 41.0, "exact", 0.02, 0.1)


def test_damaged_file_is_recomputed_and_replaced(folder):
    path = _memo.memo_path()
    with open(path, "w") as fh:
        fh.write('{"half a fi')
    assert _memo.lookup(("pseudo_true",) + ARGS) is None
    e = beck_plan._pseudo_true_cached(*ARGS)
    stored = json.loads(open_text(path))
    assert list(stored.values()) == [list(e)]


def test_nothing_is_written_without_a_cache_folder(tmp_path, monkeypatch):
    monkeypatch.setattr(_cache, "_VALUES_FOLDER", [None])
    assert _memo.memo_path() is None
    _memo.store(("x", 1.0), [2.0])
    assert _memo.lookup(("x", 1.0)) is None


def test_changed_code_reads_a_new_file(folder, monkeypatch):
    _memo.store(("x", 1.0), [2.0])
    assert _memo.lookup(("x", 1.0)) == [2.0]
    monkeypatch.setattr(_memo, "_digest", lambda: "0" * 16)
    assert _memo.lookup(("x", 1.0)) is None

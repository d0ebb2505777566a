"""The series reader's promises on awkward files (superstat/series_io.py): what it drops is
counted, and a file it cannot read is refused naming the file and the reason.

All deterministic: fixed files, fixed bytes.
"""

import numpy as np
import pytest

from superstat.series_io import load_series

RANDOM = bytes(np.random.default_rng(3).integers(0, 256, 512, dtype=np.uint8))


def test_blank_lines_of_a_one_column_csv_are_counted(tmp_path):
    """Two blank lines inside and one at the end are three blank cells of the column."""
    p = tmp_path / "one.csv"
    p.write_text("x\n1.5\n2.5\n\n\n3.5\n\n")
    r = load_series(p)
    np.testing.assert_array_equal(r.values, [1.5, 2.5, 3.5])
    assert r.dropped["blank"] == 3 and r.n_read == 6
    assert "nothing dropped" not in r.report() and "3 blank" in r.report()


def test_a_utf8_byte_order_mark_keeps_the_column_name(tmp_path):
    p = tmp_path / "bom.csv"
    p.write_bytes("\ufeffreturn,volume\n1.0,2\n3.0,4\n".encode())
    r = load_series(p, "return")
    assert r.column == "return"
    np.testing.assert_array_equal(r.values, [1.0, 3.0])


def test_utf16_with_a_byte_order_mark_is_read(tmp_path):
    p = tmp_path / "u16.csv"
    p.write_bytes("return\n1.0\n-2.0\n".encode("utf-16"))
    r = load_series(p)
    assert r.column == "return"
    np.testing.assert_array_equal(r.values, [1.0, -2.0])


@pytest.mark.parametrize("name, data", [
    ("latin1.csv", "r\u00e9turn\n1.0\n2.0\n".encode("latin-1")),
    ("random.csv", RANDOM),
    ("random.txt", RANDOM),
    ("u16-no-mark.csv", "return\n1.0\n2.0\n".encode("utf-16-le")),
])
def test_a_file_that_is_not_utf8_text_is_refused_by_name(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(ValueError, match="is not UTF-8 text") as exc:
        load_series(p)
    assert name in str(exc.value) and "codec" not in str(exc.value)


def test_random_bytes_in_a_npy_are_refused_by_name(tmp_path):
    p = tmp_path / "noise.npy"
    p.write_bytes(RANDOM)
    with pytest.raises(ValueError, match="is not a .npy file") as exc:
        load_series(p)
    assert "noise.npy" in str(exc.value) and "allow_pickle" not in str(exc.value)


def test_a_npy_of_python_objects_is_refused_by_name(tmp_path):
    p = tmp_path / "objects.npy"
    np.save(p, np.array([1.0, "a", None], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError, match="objects.npy holds Python objects") as exc:
        load_series(p)
    assert "allow_pickle" not in str(exc.value)


def test_a_directory_is_refused_as_a_directory(tmp_path):
    (tmp_path / "data.csv").mkdir()
    with pytest.raises(ValueError, match="is a directory"):
        load_series(tmp_path / "data.csv")

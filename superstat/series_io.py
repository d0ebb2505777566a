"""Reading a user's series from a file, and what was dropped on the way.

Formats, by the file's ending:

- ``.npy``: a numpy array, 1-D (or 2-D with ``column``: one column of it);
- ``.csv``: comma-separated (semicolons and tabs are recognised too); a first
  row with any cell that is not a number is a header, so ``column`` may be a
  name; otherwise ``column`` is a number, counted from 1;
- anything else: plain text, numbers separated by blanks, one row per line,
  lines starting with ``#`` skipped; ``column`` counted from 1.

Without ``column``, a file with one column is read as it is, and a file with
several columns is refused with the list of its columns.

Text is read as UTF-8 (a UTF-8 byte-order mark is skipped), or as UTF-16
when the file starts with a UTF-16 byte-order mark; any other file (binary,
Latin-1, UTF-16 without a mark) is refused, naming the file, as not UTF-8 text.
A ``.npy`` file must start with NumPy's header and hold real numbers (no
pickled objects). A folder given as the file is refused as a folder.

Missing values (blank cells and blank lines of a CSV, ``nan``, ``NA``,
``NULL``, ``-``, and non-finite numbers) are dropped, and
:class:`LoadedSeries` says how many of each: the
series is closed up over the gap, which is harmless when the gaps are few and
short against the long time T (the windows across a gap join two stretches;
see docs/series.md). A cell that is none of these and not a number is an
error naming its line, since it usually means the wrong column or file.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy is imported on use: a refused file costs no numpy import
    import numpy as np

__all__ = ["LoadedSeries", "load_series", "MISSING"]

MISSING = ("", "nan", "na", "n/a", "null", "none", "-", "?")
"""Cell texts read as a missing value (compared in lower case, blanks stripped)."""


@dataclass(frozen=True, eq=False)
class LoadedSeries:
    """``values`` (the finite values, in file order), ``column`` (the name or number
    read), ``n_read`` (values in the column), ``dropped`` (reason -> count)."""

    values: np.ndarray
    path: str
    column: str
    n_read: int
    dropped: dict

    def report(self) -> str:
        """One line: how many values were read and what was dropped, and why."""
        total = sum(self.dropped.values())
        head = (f"read {self.n_read} value(s) from {os.path.basename(self.path)} "
                f"(column {self.column})")
        if not total:
            return head + "; nothing dropped"
        why = ", ".join(f"{v} {k}" for k, v in self.dropped.items() if v)
        return (f"{head}; dropped {total} ({why}): missing values are removed and the "
                f"series closed up over the gaps; {self.values.size} values kept")


def _number(text: str):
    """``float`` of a cell, ``""`` for a blank cell, ``None`` for a missing-value word;
    raises ValueError otherwise."""
    t = text.strip()
    if not t:
        return ""
    if t.lower() in MISSING:
        return None
    return float(t)


def _is_number(text: str) -> bool:
    t = text.strip()
    if t.lower() in MISSING:
        return True
    try:
        float(t)
        return True
    except ValueError:
        return False


def _pick(header, ncols, column, path):
    """0-based index of ``column`` (name or 1-based number) among ``ncols`` columns."""
    names = header or [str(i + 1) for i in range(ncols)]
    listing = ", ".join(f"{i + 1}: {n}" for i, n in enumerate(names))
    if column is None:
        if ncols == 1:
            return 0, names[0]
        raise ValueError(f"{path} has {ncols} columns ({listing}): choose one with column "
                         "(--column on the command line: a name or a number counted from 1)")
    col = str(column).strip()
    if header and col in header:
        return header.index(col), col
    try:
        i = int(col)
    except ValueError:
        raise ValueError(f"column {column!r} is not a column of {path} ({listing})") from None
    if not 1 <= i <= ncols:
        raise ValueError(f"column must be in [1, {ncols}] for {path} ({listing}), got {i}")
    return i - 1, names[i - 1]


def _from_rows(rows, path, column, linenos, *, blank_rows_missing=False):
    """``rows``: lists of cells; ``linenos``: the file line of each row.

    ``blank_rows_missing``: a blank row after the first non-blank one is a blank cell
    of the column, counted as dropped (a CSV); otherwise blank rows are skipped."""
    full = [any(c.strip() for c in r) for r in rows]
    pairs = [(r, n) for r, n, f in zip(rows, linenos, full, strict=True) if f]
    if not pairs:
        raise ValueError(f"{path} holds no data")
    blank_rows = sum(1 for f in full[full.index(True):] if not f) if blank_rows_missing else 0
    rows = [r for r, _ in pairs]
    linenos = [n for _, n in pairs]
    header = None
    if not all(_is_number(c) for c in rows[0]):
        header = [c.strip() for c in rows[0]]
        rows, linenos = rows[1:], linenos[1:]
    ncols = len(header) if header else max(len(r) for r in rows)
    j, name = _pick(header, ncols, column, path)
    vals, dropped = [], {"blank": blank_rows, "NaN or NA": 0, "infinite": 0}
    for i, r in enumerate(rows):
        cell = r[j] if j < len(r) else ""
        try:
            v = _number(cell)
        except ValueError:
            raise ValueError(f"{path}, line {linenos[i]}: {cell.strip()!r} in column "
                             f"{name} is not a number") from None
        if v == "":
            dropped["blank"] += 1
        elif v is None or math.isnan(v):
            dropped["NaN or NA"] += 1
        elif not math.isfinite(v):
            dropped["infinite"] += 1
        else:
            vals.append(v)
    n_read = len(rows) + blank_rows
    import numpy as np  # only now: a refused file costs no numpy import

    return LoadedSeries(np.asarray(vals, np.float64), path, str(name), n_read, dropped)


def _text(path) -> str:
    """The file's text: UTF-8 (a byte-order mark skipped) or UTF-16 with a byte-order mark;
    anything else is refused, naming the file (ValueError)."""
    with open(path, "rb") as fh:
        raw = fh.read()
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        encoding = "utf-16"
    else:
        encoding = "utf-8-sig"
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{path} is not UTF-8 text (byte {raw[exc.start:exc.start + 1]!r} at offset "
            f"{exc.start} is not {encoding.replace('-sig', '')}): a binary file, or text in "
            "another encoding; save it as UTF-8 (or UTF-16 with a byte-order mark)") from None
    if "\x00" in text:
        raise ValueError(f"{path} is not UTF-8 text (it holds NUL bytes: a binary file, or "
                         "UTF-16 without a byte-order mark); save it as UTF-8")
    return text


def _npy(path):
    """The array of a ``.npy`` file; a file that is not one, or holds pickled objects, is
    refused naming the file (ValueError)."""
    import numpy as np

    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic != b"\x93NUMPY":
        raise ValueError(f"{path} is not a .npy file (it does not start with NumPy's header); "
                         "save the series with numpy.save, or give a .csv or text file")
    try:
        return np.load(path, allow_pickle=False)
    except ValueError as exc:
        if "pickle" in str(exc):
            raise ValueError(f"{path} holds Python objects (pickled), not an array of "
                             "numbers") from None
        raise ValueError(f"{path} is a damaged .npy file ({exc})") from None
    except (OSError, EOFError) as exc:
        raise ValueError(f"{path} is a damaged .npy file ({exc})") from None


def load_series(path, column=None) -> LoadedSeries:
    """Read one series from ``path`` (module docstring); returns a :class:`LoadedSeries`."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise ValueError(f"{path} is a directory, not a file: give the series file inside it")
    if not os.path.isfile(path):
        raise ValueError(f"no such file: {path}")
    ext = os.path.splitext(path)[1].lower()
    if ext == ".npy":
        import numpy as np

        arr = _npy(path)
        if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
            raise ValueError(f"{path} holds dtype {arr.dtype}, not real numbers")
        if arr.ndim == 2:
            j, name = _pick(None, arr.shape[1], column, path)
            arr = arr[:, j]
        elif arr.ndim != 1:
            raise ValueError(f"{path} holds an array of shape {arr.shape}: need 1-D, or 2-D "
                             "with a column")
        else:
            name = "1"
            if column is not None and str(column).strip() != "1":
                raise ValueError(f"{path} holds a single column: column must be 1, got "
                                 f"{column!r}")
        arr = arr.astype(np.float64)
        nan = int(np.sum(np.isnan(arr)))
        inf = int(np.sum(np.isinf(arr)))
        return LoadedSeries(arr[np.isfinite(arr)], path, name, int(arr.size),
                            {"NaN or NA": nan, "infinite": inf})
    text = _text(path)
    if ext == ".csv":
        sample = text[:4096]
        try:
            dialect = csv.Sniffer().sniff(sample, delimiters=",;\t")
        except csv.Error:
            dialect = csv.excel
        rows = list(csv.reader(text.splitlines(), dialect))
        return _from_rows(rows, path, column, list(range(1, len(rows) + 1)),
                          blank_rows_missing=True)
    keep, linenos = [], []
    for i, line in enumerate(text.splitlines()):
        if line.lstrip().startswith("#") or not line.strip():
            continue
        keep.append(line.split())
        linenos.append(i + 1)
    return _from_rows(keep, path, column, linenos)

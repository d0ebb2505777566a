"""Writing a generated block between ``<!-- BEGIN name -->`` / ``<!-- END name -->`` markers."""

from __future__ import annotations

import os
import re


def replace_block(path, begin: str, end: str, body: str, head: str = "") -> None:
    """Put ``body`` (which starts with ``begin`` and ends with ``end``) in place of the
    old block of ``path``, or append it; a new file starts with ``head``."""
    if os.path.exists(path):
        with open(path) as fh:
            text = fh.read()
    else:
        text = head
    pat = re.compile(re.escape(begin) + ".*?" + re.escape(end), re.S)
    text = (pat.sub(lambda _m: body, text) if pat.search(text)
            else text.rstrip("\n") + "\n\n" + body + "\n")
    with open(path, "w") as fh:
        fh.write(text)


def command_and_machine(script: str, argv) -> tuple[str, str]:
    """``(command line, machine line)`` for a block: how it was run, and on what."""
    import platform
    import sys

    import jax

    given = sys.argv[1:] if argv is None else argv
    cmd = f"python benchmarks/{script}" + "".join(" " + a for a in given)
    return cmd, f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__}, CPU"


def generated_body(name: str, cmd: str, note: str, machine: str, lines) -> str:
    """The text of block ``name`` (markers included) as :func:`write_generated` writes it."""
    begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
    return (f"{begin}\nCommand: `{cmd}`; {note}.  \nMachine: {machine}\n\n"
            + "\n".join(lines) + f"\n{end}")


def write_generated(path, name: str, script: str, argv, note: str, lines, head: str) -> None:
    """Write ``lines`` as the block ``name`` of ``path``, headed by the command that ran
    (``script`` with ``argv``), ``note`` after it, and the machine."""
    begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
    cmd, machine = command_and_machine(script, argv)
    replace_block(path, begin, end, generated_body(name, cmd, note, machine, lines), head)


_BLOCK = re.compile(r"<!-- BEGIN (.+?) -->\n(.*?)\n<!-- END \1 -->", re.S)


def read_blocks(text: str) -> dict:
    """``name -> (command line, machine line, body)`` of every generated block of ``text``;
    the command and machine lines are ``None`` where the block has none."""
    out = {}
    for m in _BLOCK.finditer(text):
        body = m.group(2)
        cmd = re.search(r"^Commands?\b.*$", body, re.M)
        machine = re.search(r"^Machine: (.*)$", body, re.M)
        out[m.group(1)] = (cmd.group(0) if cmd else None,
                           machine.group(1) if machine else None, body)
    return out


def start_record(script: str, argv) -> dict:
    """What a stored run keeps of how it ran: the command, the machine, the load average
    before it (1, 5, 15 min; the cores may be shared) and its start time."""
    import time

    cmd, machine = command_and_machine(script, argv)
    return {"command": cmd, "machine": machine, "load_before": list(os.getloadavg()),
            "started": time.time()}


def finish_record(rec: dict) -> dict:
    """Add the load average after the run and its wall time (s) to ``rec``; returns it."""
    import time

    rec["load_after"] = list(os.getloadavg())
    rec["wall_s"] = time.time() - rec["started"]
    return rec


def load_note(rec: dict) -> str:
    """The load line of a block: 1-min load average before and after, and the wall time."""
    return (f"load average (1 min) {rec['load_before'][0]:.1f} before, "
            f"{rec['load_after'][0]:.1f} after, on {_cores(rec)} cores shared with other "
            f"jobs; whole run {rec['wall_s']:.0f} s wall")


def _cores(rec: dict) -> str:
    m = re.search(r"(\d+) cores", rec["machine"])
    return m.group(1) if m else "?"


def stored_block(name: str, rec: dict, note: str, lines) -> str:
    """Block ``name`` (markers included) for a stored run ``rec`` (:func:`start_record`):
    the same text whether written after the run or rebuilt later from its json."""
    return generated_body(name, rec["command"], note, rec["machine"], lines)


def write_block_text(path, name: str, body: str, head: str) -> None:
    """Put the block text ``body`` (from :func:`stored_block`) in place of block ``name``."""
    replace_block(path, f"<!-- BEGIN {name} -->", f"<!-- END {name} -->", body, head)


def roundtrip(obj):
    """``obj`` as it reads back from its json (numpy numbers and tuples become plain ones),
    so that the block written after a run is the one rebuilt from the stored file."""
    import json

    import numpy as np

    def conv(x):
        if isinstance(x, np.ndarray):
            return x.tolist()
        if isinstance(x, np.generic):
            return x.item()
        if hasattr(x, "__array__"):  # a jax array
            return np.asarray(x).tolist()
        raise TypeError(type(x))

    return json.loads(json.dumps(obj, default=conv))


def dump_json(path, obj) -> None:
    """Write ``obj`` (already :func:`roundtrip`-ed) to ``path``."""
    import json

    with open(path, "w") as fh:
        json.dump(obj, fh, indent=1)
        fh.write("\n")

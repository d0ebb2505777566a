"""Writing a generated block between ``<!-- BEGIN name -->`` / ``<!-- END name -->`` markers."""

from __future__ import annotations

import os
import re


def replace_block(path, begin: str, end: str, body: str, head: str = "") -> None:
    """Put ``body`` (which starts with ``begin`` and ends with ``end``) in place of the
    old block of ``path``, or append it; a new file starts with ``head``."""
    text = open(path).read() if os.path.exists(path) else head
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

"""``vheval execute`` without Typer: the common command line, run with a light import path.

``vheval execute`` is the command that batch evaluation calls, often once per small batch, and
Typer, Click, Rich and the pydantic adapters Typer loads to convert options cost about as much
CPU as executing hundreds of programs (docs/design/interpreter.md, Speed). :func:`run_if_plain`
runs a command line made only of ``execute`` and its own options, each once
(``--input``, ``--output``, ``--semantics``, ``--id-mode``, ``--jobs``, ``--equivalence``, as
``--opt value`` or ``--opt=value``), with values Typer would accept unchanged; it calls the
same function as ``vheval_cli.execute_cmd.execute_cmd`` and keeps the error boundary's messages
and exit codes (``vheval_cli._common``, imported only when something fails). Anything else
(``--help``, another command, an unknown or repeated option, a value Typer would check or
reject, such as ``--jobs 0`` or an unreadable path) returns None and goes to Typer.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["DEFAULT_ID_MODE", "DEFAULT_SEMANTICS", "execute_files", "parse_plain",
           "run_if_plain"]

DEFAULT_SEMANTICS = "vh-dataset"
DEFAULT_ID_MODE = "node"

_OPTIONS = frozenset({"--input", "--output", "--semantics", "--id-mode", "--jobs",
                      "--equivalence"})
_PATHS = ("--input", "--output", "--equivalence")


def parse_plain(argv: Sequence[str]) -> dict[str, str] | None:
    """The options of a plain ``execute`` command line, or None when Typer must read it."""
    if not argv or argv[0] != "execute":
        return None
    opts: dict[str, str] = {}
    i = 1
    while i < len(argv):
        tok = argv[i]
        if tok.startswith("--") and "=" in tok:
            name, value = tok.split("=", 1)
            i += 1
        elif i + 1 < len(argv):
            name, value = tok, argv[i + 1]
            i += 2
        else:
            return None
        if (name not in _OPTIONS or name in opts or not value or value.startswith("-")
                or "\x00" in value):
            return None
        opts[name] = value
    if "--input" not in opts or "--output" not in opts:
        return None
    jobs = opts.get("--jobs", "1")
    if not (jobs.isascii() and jobs.isdigit()) or int(jobs) < 1:
        return None
    for name in _PATHS:  # Typer's Path check: an existing path must be readable
        path = opts.get(name)
        if path is not None and os.path.exists(path) and not os.access(path, os.R_OK):
            return None
    return opts


def execute_files(input: Path, output: Path, *, semantics: str, id_mode: str, jobs: int,
                  equivalence: Path | None) -> str:
    """Execute a JSONL batch into ``output``; the one-line summary both entry points print."""
    from vheval.env.batch import execute_jsonl, load_equivalence

    eq = load_equivalence(equivalence) if equivalence is not None else None
    s = execute_jsonl(input, output, semantics=semantics, id_mode=id_mode, jobs=jobs,
                      equivalence=eq, reads=[equivalence] if equivalence is not None else [])
    return (f"{s.n} lines: {s.n_executable} executable, {s.n_input_errors} input errors"
            f" ({semantics}, id mode {id_mode}) -> {output}")


def run_if_plain(argv: Sequence[str]) -> int | None:
    """Run a plain ``execute`` command line (see the module doc) and return its exit code;
    None (nothing done) when it is not one."""
    opts = parse_plain(argv)
    if opts is None:
        return None
    from vheval.errors import EXIT_RUNTIME, VhevalError

    try:
        eq_path = opts.get("--equivalence")
        line = execute_files(Path(opts["--input"]), Path(opts["--output"]),
                             semantics=opts.get("--semantics", DEFAULT_SEMANTICS),
                             id_mode=opts.get("--id-mode", DEFAULT_ID_MODE),
                             jobs=int(opts.get("--jobs", "1")),
                             equivalence=Path(eq_path) if eq_path is not None else None)
        from vheval.terminal import make_console

        make_console().print(line, highlight=False, markup=False)
    except VhevalError as exc:
        from vheval_cli._common import fail

        fail(exc)
        return exc.exit_code
    except BrokenPipeError:  # Click's main: the reader of stdout went away, exit 1 quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except KeyboardInterrupt:  # as VhevalGroup.invoke: one paragraph, exit 130
        from vheval_cli._common import EXIT_INTERRUPTED, interrupted

        interrupted()
        return int(EXIT_INTERRUPTED)
    except Exception as exc:  # noqa: BLE001 - the error boundary, as VhevalGroup.invoke's
        from vheval_cli._common import fail, fail_unexpected, machine_failure

        disk = machine_failure(exc)
        if disk is not None:
            fail(disk)
            return int(disk.exit_code)
        fail_unexpected(exc)
        return EXIT_RUNTIME
    return 0

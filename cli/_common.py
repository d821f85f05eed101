"""Shared CLI plumbing: option aliases, the error boundary, consoles.

Only here are library errors turned into messages and exit codes (the scheme is in
``vheval.errors``): 0 ok; 1 the thing checked failed (a regression, a non-executable program);
2 usage, configuration or input error; 3 an unexpected runtime failure.
"""

from __future__ import annotations

import math
import os
import sys
import traceback
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from typer.core import TyperGroup, TyperOption

from vheval.errors import EXIT_RUNTIME, VhevalError
from vheval.terminal import make_console, styled

if TYPE_CHECKING:  # typer >= 0.29 vendors click; its Context is the supertype's
    from typer._click.core import Context

__all__ = ["AddressOpt", "BackendOpt", "DataOpt", "JsonOpt", "ShardsOpt", "VhevalGroup", "console",
           "err_console", "fail", "fail_unexpected", "finite", "finite_in", "seed_option"]

#: no markup is parsed and every control character is shown visibly (vheval.terminal): paths,
#: names and model output are printed as they are, never as markup or escape sequences
console = make_console()
err_console = make_console(stderr=True)

DataOpt = Annotated[
    Path | None,
    typer.Option(
        "--data",
        help="VirtualHome data root (dir, .zip or .tar.*; must exist); default $VHEVAL_DATA, "
        "else the user data dir when it holds data, else ../shared/virtualhome beside the "
        "source checkout.",
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")]
BackendOpt = Annotated[str, typer.Option(
    "--backend", help="Where runs execute: local (this process) or ray (needs the ray extra).")]
AddressOpt = Annotated[str | None, typer.Option(
    "--address", help="Ray cluster to join (auto or HOST:PORT; default: start a local Ray).")]
ShardsOpt = Annotated[int | None, typer.Option(
    "--shards", help="Ray: cut each run into at most N shards of episodes (default 1).")]


def finite(value: float | None) -> float | None:
    """Typer callback of every float option: NaN and infinity are usage errors (exit 2), never
    values (``--tolerance nan`` would switch a regression gate off)."""
    if value is not None and not math.isfinite(value):
        raise typer.BadParameter(f"expected a finite number, got {value}")
    return value


def finite_in(low: float | None = None, high: float | None = None, *,
              low_open: bool = False, high_open: bool = False) -> Any:
    """A :func:`finite` callback that also checks ``low <= value <= high`` (``<`` when open)."""

    def check(value: float | None) -> float | None:
        finite(value)
        if value is None:
            return None
        if low is not None and (value < low or (low_open and value == low)):
            raise typer.BadParameter(f"expected a number {'>' if low_open else '>='} {low}, "
                                     f"got {value}")
        if high is not None and (value > high or (high_open and value == high)):
            raise typer.BadParameter(f"expected a number {'<' if high_open else '<='} {high}, "
                                     f"got {value}")
        return value

    return check


def _seed(value: int | None) -> int | None:
    from vheval.errors import ConfigError
    from vheval.seeds import check_seed

    if value is not None:
        try:
            check_seed(value)
        except ConfigError as exc:
            raise typer.BadParameter(exc.message) from None
    return value


def seed_option(help: str) -> Any:
    """A ``--seed`` option bounded to ``0 <= seed < 2**32`` (exit 2 otherwise, see
    :mod:`vheval.seeds`)."""
    return typer.Option(help=help, callback=_seed)


def _flag_type(self: TyperOption, ctx: Any) -> str | None:
    """Boolean flags take no value: show no ``<bool>`` type in help (``--no-cache true`` is
    rejected, so the help must not suggest it)."""
    if self.is_flag and self.metavar is None:
        return None
    return _option_type(self, ctx)


_option_type = TyperOption.display_type_rich
TyperOption.display_type_rich = _flag_type  # type: ignore[method-assign]


def fail(exc: VhevalError) -> None:
    """Print one readable paragraph for a user error (no traceback)."""
    err_console.print(styled(("error:", "bold red"), " ", exc.message), highlight=False,
                      soft_wrap=True)
    if exc.hint:
        err_console.print(styled(("fix:", "bold"), " ", exc.hint), highlight=False, soft_wrap=True)


def fail_unexpected(exc: BaseException) -> None:
    """One paragraph for a bug or an environment failure vheval did not anticipate (exit 3).

    The traceback is shown only with ``VHEVAL_DEBUG=1``; users get the type, the message and
    where to look, never a wall of frames.
    """
    where = ""
    tb = traceback.extract_tb(exc.__traceback__)
    if tb:
        last = tb[-1]
        where = f" (at {Path(last.filename).name}:{last.lineno})"
    err_console.print(
        styled(("internal error:", "bold red"), f" {type(exc).__name__}: {exc}{where}"),
        highlight=False, soft_wrap=True,
    )
    err_console.print(
        styled(("fix:", "bold"), " this is a vheval bug or an environment failure; rerun with "
               "VHEVAL_DEBUG=1 for the traceback and report it. Finished work in the run "
               "directory is kept."),
        highlight=False, soft_wrap=True,
    )
    if os.environ.get("VHEVAL_DEBUG"):
        traceback.print_exception(exc, file=sys.stderr)


#: the shell's code for a command stopped by SIGINT (128 + 2)
EXIT_INTERRUPTED = 130


def interrupted() -> None:
    """The one paragraph after Ctrl-C: what was kept and how to go on."""
    err_console.print(
        styled(("interrupted:", "bold yellow"), " stopped by Ctrl-C (exit 130). Nothing "
               "half-written was left: outputs are complete or absent, and the records of "
               "every finished episode are kept in the run directory."), soft_wrap=True)
    err_console.print(styled(("fix:", "bold"), " rerun the same command to resume where it "
                             "stopped"), soft_wrap=True)


def machine_failure(exc: BaseException) -> VhevalError | None:
    """A full disk (or quota, read-only file system, I/O error) as a clean error, else None."""
    import sqlite3

    from vheval.fileio import DISK_ERRNOS, disk_error

    if isinstance(exc, OSError) and exc.errno in DISK_ERRNOS:
        return disk_error(exc.filename or "an output file", exc)
    if isinstance(exc, sqlite3.OperationalError) and "disk is full" in str(exc):
        return disk_error("the model-output cache", OSError(28, str(exc)))
    return None


def _is_click_control_flow(exc: BaseException) -> bool:
    """Click/Typer's own exceptions (usage errors, Exit, Abort) keep their meaning and codes."""
    mod = type(exc).__module__
    return mod.startswith(("click", "typer"))


class VhevalGroup(TyperGroup):
    """Root command group: the single place where an exception becomes an exit code."""

    def invoke(self, ctx: Context) -> Any:
        try:
            return super().invoke(ctx)
        except VhevalError as exc:
            fail(exc)
            raise typer.Exit(exc.exit_code) from None
        except BrokenPipeError:
            # stdout's reader went away (`vheval ... | head`): not a vheval failure; Click's
            # main() ends such a run quietly (exit 1), as it does outside a command
            raise
        except KeyboardInterrupt:
            interrupted()
            raise typer.Exit(EXIT_INTERRUPTED) from None
        except Exception as exc:
            if _is_click_control_flow(exc):
                raise
            disk = machine_failure(exc)
            if disk is not None:  # a full disk is the machine's, not a vheval bug
                fail(disk)
                raise typer.Exit(disk.exit_code) from None
            fail_unexpected(exc)
            raise typer.Exit(EXIT_RUNTIME) from None

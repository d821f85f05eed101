"""Shared CLI plumbing: option aliases, the error boundary, consoles.

Only here are library errors turned into messages and exit codes:
0 ok, 1 error (or a CI-gate regression in ``vheval compare``), 2 usage/config error.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from typer.core import TyperGroup

from vheval.errors import VhevalError

if TYPE_CHECKING:  # typer >= 0.29 vendors click; its Context is the supertype's
    from typer._click.core import Context

__all__ = ["DataOpt", "JsonOpt", "VhevalGroup", "console", "err_console", "fail"]

console = Console()
err_console = Console(stderr=True)

DataOpt = Annotated[
    Path | None,
    typer.Option(
        "--data",
        help="VirtualHome data root (dir, .zip or .tar.*); default $VHEVAL_DATA or the user data dir.",
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")]


def fail(exc: VhevalError) -> None:
    """Print one readable paragraph for a user error (no traceback)."""
    err_console.print(f"[bold red]error:[/] {escape(exc.message)}", highlight=False, soft_wrap=True)
    if exc.hint:
        err_console.print(f"[bold]fix:[/] {escape(exc.hint)}", highlight=False, soft_wrap=True)


class VhevalGroup(TyperGroup):
    """Root command group: the single place where ``VhevalError`` becomes an exit code."""

    def invoke(self, ctx: Context) -> Any:
        try:
            return super().invoke(ctx)
        except VhevalError as exc:
            fail(exc)
            raise typer.Exit(exc.exit_code) from None

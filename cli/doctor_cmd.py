"""``vheval doctor``."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import typer
from rich.console import RenderableType
from rich.table import Table
from rich.text import Text
from vheval_cli._common import DataOpt, JsonOpt, console

from vheval.terminal import styled

#: below this many columns the checks are listed instead of tabled (nothing may be cut)
NARROW = 110
_STYLE = {"ok": "green", "missing": "bold red", "optional": "yellow"}


def doctor(data: DataOpt = None, as_json: JsonOpt = False) -> None:
    """Report what is present and what is missing, with the command that fixes each."""
    from vheval.doctor import as_json as to_json
    from vheval.doctor import diagnose

    checks = diagnose(data)
    if as_json:
        typer.echo(json.dumps(to_json(checks), indent=2))
    else:
        for part in render_checks(checks, width=console.width):
            console.print(part, soft_wrap=isinstance(part, Text), highlight=False)
    if any(c.status == "missing" for c in checks):
        raise typer.Exit(1)


def render_checks(checks: Sequence[Any], *, width: int) -> list[RenderableType]:
    """A table on a wide terminal; on a narrow one a list whose long paths wrap, never cut."""
    if width >= NARROW:
        table = Table("check", "status", "detail", "fix", title="vheval doctor")
        for column in table.columns:
            column.overflow = "fold"
        for c in checks:
            table.add_row(c.name, Text(c.status, style=_STYLE[c.status]), c.detail, c.fix)
        return [table]
    parts: list[RenderableType] = [Text("vheval doctor", style="bold")]
    for c in checks:
        line = styled((f"{c.status:>8}", _STYLE[c.status]), f" {c.name}: ")
        line.append(c.detail)
        if c.fix:
            line.append("\n         fix: ", style="bold")
            line.append(c.fix)
        parts.append(line)
    return parts


def register(app: typer.Typer, **_: typer.Typer) -> None:
    app.command("doctor")(doctor)

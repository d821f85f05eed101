"""``vheval doctor``."""

from __future__ import annotations

import json

import typer
from rich.table import Table
from vheval_cli._common import DataOpt, JsonOpt, console


def doctor(data: DataOpt = None, as_json: JsonOpt = False) -> None:
    """Report what is present and what is missing, with the command that fixes each."""
    from vheval.doctor import as_json as to_json
    from vheval.doctor import diagnose

    checks = diagnose(data)
    if as_json:
        typer.echo(json.dumps(to_json(checks), indent=2))
    else:
        table = Table("check", "status", "detail", "fix", title="vheval doctor")
        style = {"ok": "green", "missing": "bold red", "optional": "yellow"}
        for c in checks:
            table.add_row(c.name, f"[{style[c.status]}]{c.status}[/]", c.detail, c.fix)
        console.print(table)
    if any(c.status == "missing" for c in checks):
        raise typer.Exit(1)


def register(app: typer.Typer, **_: typer.Typer) -> None:
    app.command("doctor")(doctor)

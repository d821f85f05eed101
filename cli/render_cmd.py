"""``vheval render``: draw a state graph schematically, for inspection."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from vheval_cli._common import console

from vheval.errors import ConfigError


def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit():
        raise ConfigError(f"--size must look like 384x288, got {text!r}")
    return int(w), int(h)


def render_cmd(
    graph: Annotated[Path, typer.Option("--graph", help="State graph JSON (bare or init_and_final).")],
    out: Annotated[Path, typer.Option("--out", help="PNG file to write.")],
    view: Annotated[str, typer.Option("--view", help="auto | first-person | front-person.")] = "auto",
    geometry: Annotated[
        Path | None, typer.Option("--geometry", help="Graph with bounding boxes (TestSceneN_graph.json).")
    ] = None,
    size: Annotated[str, typer.Option("--size", help="WIDTHxHEIGHT in pixels.")] = "384x288",
) -> None:
    """Render a graph as a schematic image (a stand-in for the Unity renderer)."""
    from vheval.env.render import render_file
    from vheval.fileio import check_output_path

    check_output_path(out, inputs=[graph] + ([geometry] if geometry is not None else []),
                      option="--out")
    path = render_file(graph, out, view=view, geometry=geometry, size=_size(size))
    console.print(f"wrote {path} ({view}, schematic)")


def register(app: typer.Typer, **_: typer.Typer) -> None:
    app.command("render")(render_cmd)

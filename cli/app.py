"""The ``vheval`` command. Each command module registers itself; none imports torch at load time."""

from __future__ import annotations

from typing import Annotated

import typer
from vheval_cli._common import VhevalGroup

from vheval import __version__

app = typer.Typer(
    name="vheval",
    cls=VhevalGroup,
    help="Evaluate SUM -> APM household agents in VirtualHome: run, execute, score, report.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
data_app = typer.Typer(help="Inspect, fetch and build VirtualHome data.", no_args_is_help=True)
bench_app = typer.Typer(help="Benchmarks (speed ratios against a baseline in the same run).",
                        no_args_is_help=True)
setup_app = typer.Typer(help="Install optional assets (SPICE's CoreNLP jars...).",
                        no_args_is_help=True)
train_app = typer.Typer(help="Fine-tune SUM and APM checkpoints.", no_args_is_help=True)
app.add_typer(data_app, name="data")
app.add_typer(bench_app, name="bench")
app.add_typer(setup_app, name="setup")
app.add_typer(train_app, name="train")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"vheval {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")
    ] = False,
) -> None:
    """vheval: evaluation and metrics for embodied household agents in VirtualHome."""


def _register_all() -> None:
    import importlib
    import pkgutil

    import vheval_cli

    for mod in sorted(m.name for m in pkgutil.iter_modules(vheval_cli.__path__)):
        if mod.endswith("_cmd"):
            module = importlib.import_module(f"vheval_cli.{mod}")
            module.register(app, data=data_app, bench=bench_app, setup=setup_app, train=train_app)


_register_all()


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()

"""The ``vheval`` command. Each command module registers itself; none imports torch at load time.

The Typer app is built on first use (``from vheval_cli.app import app`` builds it), so importing
this module is cheap: :func:`main` runs a plain ``vheval execute --input X --output Y [...]``
without Typer, Click, Rich or pydantic (:mod:`vheval_cli.fast_execute`; the same function, the
same output, exit codes and messages), and hands every other command line to Typer.
"""

import sys
from typing import TYPE_CHECKING, Annotated, Any

if TYPE_CHECKING:
    import typer

__all__ = ["get_app", "main"]  # and, built on first use: app, data_app, bench_app, ...

_APPS: dict[str, Any] = {}


def _version(value: bool) -> None:
    import typer

    from vheval import __version__

    if value:
        typer.echo(f"vheval {__version__}")
        raise typer.Exit()


def _build() -> dict[str, Any]:
    """The Typer app with every command registered (once per process)."""
    if _APPS:
        return _APPS
    import importlib
    import pkgutil

    import typer
    import vheval_cli
    from vheval_cli._common import VhevalGroup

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

    @app.callback()  # no `from __future__ import annotations` here: Typer evaluates these
    def _root(
        version: Annotated[
            bool, typer.Option("--version", callback=_version, is_eager=True,
                               help="Show the version.")
        ] = False,
    ) -> None:
        """vheval: evaluation and metrics for embodied household agents in VirtualHome."""

    for mod in sorted(m.name for m in pkgutil.iter_modules(vheval_cli.__path__)):
        if mod.endswith("_cmd"):
            module = importlib.import_module(f"vheval_cli.{mod}")
            module.register(app, data=data_app, bench=bench_app, setup=setup_app, train=train_app)
    _APPS.update(app=app, data_app=data_app, bench_app=bench_app, setup_app=setup_app,
                 train_app=train_app)
    return _APPS


def __getattr__(name: str) -> Any:
    """``app``, ``data_app``, ``bench_app``, ``setup_app``, ``train_app``: built on first use."""
    if name in ("app", "data_app", "bench_app", "setup_app", "train_app"):
        return _build()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def get_app() -> "typer.Typer":
    """The root Typer app (built on first use)."""
    app: typer.Typer = _build()["app"]
    return app


def main() -> None:
    """Console-script entry point."""
    from vheval_cli.fast_execute import run_if_plain

    code = run_if_plain(sys.argv[1:])
    if code is not None:
        sys.exit(code)
    get_app()()


if __name__ == "__main__":
    main()

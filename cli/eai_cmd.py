"""``vheval eai ...``: EAI (Embodied Agent Interface) action sequencing as its users run it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from vheval_cli._common import console

DATA_HELP = "VirtualHome data root (default: $VHEVAL_DATA, the user data dir, ../shared/virtualhome)."


def prompts_cmd(
    output_dir: Annotated[Path, typer.Option("--output-dir", help="Where to write "
                                             "virtualhome/generate_prompts/action_sequencing/"
                                             "helm_prompt.json (eai-eval's layout).")] = Path("output"),
    data: Annotated[Path | None, typer.Option("--data", help=DATA_HELP)] = None,
) -> None:
    """EAI's generate_prompts mode: the action-sequencing prompt of each of the 342 tasks."""
    from vheval.eai.prompts import generate_prompts, prompts_path, write_prompts
    from vheval.eai.tasks import load_task_set
    from vheval.fileio import check_output_path
    from vheval.paths import data_root

    tasks = load_task_set(data_root(data))
    target = prompts_path(output_dir)
    target.parent.mkdir(parents=True, exist_ok=True)
    check_output_path(target, option="--output-dir")
    path = write_prompts(generate_prompts(tasks), output_dir)
    console.print(f"wrote {len(tasks.specs)} prompts to {path}")


def register(app: typer.Typer, **_: typer.Typer) -> None:
    eai_app = typer.Typer(help="EAI's VirtualHome action sequencing: prompts and evaluation "
                               "(eai-eval's files and layout).", no_args_is_help=True)
    eai_app.command("prompts")(prompts_cmd)
    app.add_typer(eai_app, name="eai")

"""Running episodes end to end: rollouts, the model-output cache, run directories, resume.

Design notes: docs/design/pipeline.md.
"""

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vheval.pipeline.cache import CACHE_VERSION, OutputCache
    from vheval.pipeline.config import RunConfig
    from vheval.pipeline.progress import summary_table
    from vheval.pipeline.rundir import RunDir, read_records
    from vheval.pipeline.runner import RunResult, prepare, run
    from vheval.pipeline.selection import Selection, select

#: public name -> its module, imported on first use: readers of a run directory (report,
#: compare) import ``vheval.pipeline.records`` without the runner's model stack
_LAZY = {
    "CACHE_VERSION": "cache", "OutputCache": "cache", "RunConfig": "config",
    "summary_table": "progress", "RunDir": "rundir", "read_records": "rundir",
    "RunResult": "runner", "prepare": "runner", "run": "runner", "Selection": "selection",
    "select": "selection",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'vheval.pipeline' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f"vheval.pipeline.{module}"), name)
    globals()[name] = value
    return value


__all__ = [
    "CACHE_VERSION",
    "OutputCache",
    "RunConfig",
    "RunDir",
    "RunResult",
    "Selection",
    "prepare",
    "read_records",
    "run",
    "select",
    "summary_table",
]

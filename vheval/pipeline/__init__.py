"""Running episodes end to end: rollouts, the model-output cache, run directories, resume.

Design notes: docs/design/pipeline.md.
"""

from vheval.pipeline.cache import CACHE_VERSION, OutputCache
from vheval.pipeline.config import RunConfig
from vheval.pipeline.progress import summary_table
from vheval.pipeline.rundir import RunDir, read_records
from vheval.pipeline.runner import RunResult, prepare, run
from vheval.pipeline.selection import Selection, select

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

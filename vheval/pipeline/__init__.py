"""Running episodes end to end: rollouts, the model-output cache, run directories, resume."""

from vheval.pipeline.cache import CACHE_VERSION, OutputCache
from vheval.pipeline.config import RunConfig
from vheval.pipeline.rundir import RunDir

__all__ = ["CACHE_VERSION", "OutputCache", "RunConfig", "RunDir"]

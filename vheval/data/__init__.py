"""Data loading: official VirtualHome layouts read in place, and the benchmarks built on them.

See docs/design/data.md.
"""

from vheval.data.benchmark import Benchmark, EnvInfo, benchmark_from_layout, load_benchmark
from vheval.data.episode import Episode, GraphRef, Split
from vheval.data.goals import GoalSpec, load_goal_specs
from vheval.data.graphs import clear_graph_cache, load_graph, read_json
from vheval.data.layout import DataLayout, find_layout
from vheval.data.programs import (
    ProgramFile,
    ProgramRecord,
    index_programs,
    iter_program_records,
    parse_program_file,
)
from vheval.data.resources import Resources, load_resources
from vheval.data.sources import DataSource, open_source

__all__ = [
    "Benchmark",
    "DataLayout",
    "DataSource",
    "EnvInfo",
    "Episode",
    "GoalSpec",
    "GraphRef",
    "ProgramFile",
    "ProgramRecord",
    "Resources",
    "Split",
    "benchmark_from_layout",
    "clear_graph_cache",
    "find_layout",
    "index_programs",
    "iter_program_records",
    "load_benchmark",
    "load_goal_specs",
    "load_graph",
    "load_resources",
    "open_source",
    "parse_program_file",
    "read_json",
]

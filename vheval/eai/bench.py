"""``vheval bench eai``: the whole ``vheval eai evaluate`` against eai-eval 1.0.5, same files,
same run.

Inputs: an EAI response folder, or (default) the nine generated kinds of plans
(:data:`~vheval.eai.synth.BENCH_KINDS`) for every task. Each side runs as its own child process
under the same ``PYTHONHASHSEED``: eai-eval's action-sequencing evaluation (as its CLI calls it),
then ``vheval eai evaluate --jobs N`` (both policies, all output files). Measured per child with
``wait4``: wall time, CPU time (user + system), peak RSS. Then the compat figures are checked
against eai-eval's files, plan for plan (:mod:`vheval.eai.crosscheck`): a speed ratio is reported
only beside that verdict. Without eai-eval installed it is a ConfigError, never a constant.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from vheval.eai.peer import require_eai_eval

__all__ = ["BenchResult", "Side", "run_bench"]

_DRIVER = Path(__file__).resolve().parent / "peer_driver.py"


@dataclass(frozen=True, slots=True)
class Side:
    """One side's cost."""

    wall_s: float
    cpu_s: float
    peak_rss_mb: float
    returncode: int


@dataclass(frozen=True, slots=True)
class BenchResult:
    eai_eval: Side
    vheval: Side
    wall_ratio: float | None
    cpu_ratio: float | None
    plans: int
    models: int
    jobs: int
    hash_seed: str
    mismatches: list[str]
    """Differences between eai-eval's files and vheval's compat ones (empty: verdict for
    verdict)."""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def _timed(cmd: list[str], env: dict[str, str], cwd: str) -> Side:
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    assert proc.stderr is not None
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.stderr.write(err.decode("utf-8", "replace")[-3000:])
    return Side(wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0,
                proc.returncode)


def _generate(data: Path, root: Path) -> None:
    from vheval.eai.synth import BENCH_KINDS, suite, write_outputs
    from vheval.eai.tasks import iter_tasks, load_task_set

    ts = load_task_set(data)
    order = {f: i for i, f in enumerate(ts.specs)}
    for kind, recs in suite(iter_tasks(ts), BENCH_KINDS).items():
        write_outputs(root, kind, sorted(recs, key=lambda r: order[r["identifier"]]))


def run_bench(data: Path, *, llm_response_path: Path | None = None, jobs: int = 1,
              hash_seed: str = "0", workdir: Path | None = None) -> BenchResult:
    """Run both sides on the same files (see the module docstring)."""
    from vheval.eai.runner import find_outputs

    eai_path = require_eai_eval()
    work = Path(workdir or tempfile.mkdtemp(prefix="vheval-bench-eai-"))
    inputs = llm_response_path or work / "in"
    if llm_response_path is None:
        _generate(data, inputs)
    files = find_outputs(inputs)
    plans = sum(len(json.loads(p.read_text(encoding="utf-8"))) for p in files)
    env = {**os.environ, "PYTHONHASHSEED": hash_seed}
    eai_env = {**env, "PYTHONPATH": os.pathsep.join(
        [str(eai_path), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
    (work / "eai_logs").mkdir(parents=True, exist_ok=True)
    eai = _timed([sys.executable, str(_DRIVER), "evaluate", str(inputs),
                  str((work / "eai").resolve())], eai_env, str(work / "eai_logs"))
    ours = _timed([sys.executable, "-m", "vheval_cli.app", "eai", "evaluate",
                   "--llm-response-path", str(inputs), "--output-dir", str(work / "vheval"),
                   "--jobs", str(jobs), "--data", str(data)], env, str(work))
    if eai.returncode == 0:  # judged again under the same hash seed, in a child
        res = subprocess.run([sys.executable, "-m", "vheval.eai.crosscheck", str(data),
                              str(inputs), str(work / "eai"), str(work / "eai_logs")],
                             env=env, capture_output=True, text=True, check=False)
        found = json.loads(res.stdout) if res.returncode == 0 else [res.stderr[-2000:]]
    else:
        found = [f"eai-eval exited with {eai.returncode}"]
    return BenchResult(
        eai, ours,
        None if ours.wall_s <= 0 or eai.returncode else eai.wall_s / ours.wall_s,
        None if ours.cpu_s <= 0 or eai.returncode else eai.cpu_s / ours.cpu_s,
        plans, len(files), jobs, hash_seed, [str(m) for m in found])

"""Verdict for verdict with eai-eval 1.0.5 on generated plans of every kind: equal summary.json,
equal error_info.json (executable, error_type, error_action, actions) and equal per-plan goal
results (read from eai-eval's log), in compat mode, under one fixed hash seed.

eai-eval judges about a plan a second (several under load), so CI runs a few tasks per kind;
the full 9 x 342 comparison is `vheval bench eai` (docs/design/eai.md has its last result).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vheval.eai.crosscheck import read_eai_results
from vheval.eai.peer import eai_eval_path, run_eai_eval
from vheval.eai.synth import KINDS, suite, write_outputs
from vheval.eai.tasks import iter_tasks, load_task_set

pytestmark = [pytest.mark.peer, pytest.mark.slow]

# two action goals (their order follows the hash seed), SLEEP with a relation goal, and a task
# with two relation goals (dropped by EAI's gold filter): 42 plans; eai-eval takes 0.2-1 s a
# plan on an idle core (FINDINGS.md). tests/eai/test_evaluate.py covers PUTIN, wrong order...
TASKS = {"1003_2", "1027_2", "27_2"}
SEED = "0"
COMPARED = [k for k in KINDS if k != "lower_verb"]  # lower_verb aborts eai-eval's run


@pytest.fixture(scope="module")
def eai_eval() -> Path:
    path = eai_eval_path()
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("eai-eval is not installed in CI (make install-test installs it)")
        pytest.skip("eai-eval 1.0.5 not installed (make install-test)")
    return path


def test_compat_equals_eai_eval_plan_for_plan(eai_eval: Path, shared_vh: Path,
                                              tmp_path: Path) -> None:
    ts = load_task_set(shared_vh)
    inputs = tmp_path / "in"
    for kind, recs in suite(iter_tasks(ts, TASKS), COMPARED).items():
        write_outputs(inputs, kind, recs)
    run = run_eai_eval("evaluate", inputs, tmp_path / "eai", hash_seed=SEED, timeout_s=1800,
                       log_dir=tmp_path / "logs")
    assert run.returncode == 0, run.stderr_tail
    assert all(read_eai_results(tmp_path / "eai", k) is not None for k in COMPARED)
    res = subprocess.run(
        [sys.executable, "-m", "vheval.eai.crosscheck", str(shared_vh), str(inputs),
         str(tmp_path / "eai"), str(tmp_path / "logs")],
        capture_output=True, text=True, env={**os.environ, "PYTHONHASHSEED": SEED},
        timeout=600, check=False)
    assert res.returncode == 0, res.stderr[-3000:]
    assert json.loads(res.stdout) == []


def test_a_plan_eai_eval_aborts_on_is_reported_not_scored(shared_vh: Path,
                                                          tmp_path: Path) -> None:
    from vheval.eai.runner import evaluate_models, load_inputs

    ts = load_task_set(shared_vh)
    recs = suite(iter_tasks(ts, {"152_2"}), ["lower_verb"])["lower_verb"]  # a counted task
    ev = evaluate_models(ts, load_inputs([write_outputs(tmp_path, "lower_verb", recs)], ts))
    compat = ev.results["compat"]["lower_verb"]
    assert compat.summary is None and compat.crash is not None and "KeyError" in compat.crash
    assert ev.results["corrected"]["lower_verb"].summary is not None

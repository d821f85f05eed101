"""The project's own CI gate: the embedded benchmark, run now, against the committed baseline.

A change that moves a demo number (interpreter, metrics, models, data) fails here until
``reports/demo`` is regenerated on purpose (``vheval tables --grid reports/demo_grid.toml``).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vheval.pipeline import RunConfig, run
from vheval.report import compare_runs


@pytest.mark.slow
@pytest.mark.java
def test_demo_run_does_not_regress_against_the_committed_baseline(
        repo_root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    demo = repo_root / "reports" / "demo"
    manifest_path = demo / "grid_manifest.json"
    if not manifest_path.is_file():
        pytest.skip("reports/demo not generated")
    manifest = json.loads(manifest_path.read_text())
    cell = next(c for c in manifest["cells"] if (c["sum"], c["apm"]) == ("oracle", "retrieval"))
    baseline = demo / cell["run_dir"]
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))  # nothing reused from elsewhere
    base_cfg = json.loads((baseline / "manifest.json").read_text())["config"]
    current = run(RunConfig(sum="oracle", apm="retrieval", envs=tuple(base_cfg["envs"]),
                            seeds=tuple(base_cfg["seeds"]), output=tmp_path / "current",
                            progress=False))
    result = compare_runs(baseline, current.run_dir, n_resamples=2000)
    assert result.ok, f"regressions against {baseline}: {result.regressions}"
    # the same code on the same data reproduces the baseline exactly
    assert json.loads((baseline / "scores.json").read_text())["rows"] == current.scores["rows"]

"""The project's own CI gate: the embedded benchmark, run now, against the committed baseline.

A change that moves a demo number (interpreter, metrics, models, decoding, data) fails here
until ``reports/demo`` is regenerated on purpose (``rm -rf reports/demo && vheval tables --grid
reports/demo_grid.toml --out reports/demo``). Two cells are rerun from scratch: the baselines
(oracle SUM + retrieval APM) and a bundled *trained* SUM and APM (tiny BLIP -> BART), scored
with every metric of the grid, METEOR (Java) included, so the Hugging Face adapters, grammar
decoding and the caption metrics are all under the gate. Under ``CI=true`` a missing baseline,
Java or ``../shared`` is a failure, not a skip.
"""

from __future__ import annotations

import copy
import json
import os
import shutil
from pathlib import Path
from typing import Any

import pytest

from vheval.pipeline import RunConfig, run
from vheval.report import compare_runs

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "virtualhome"


def _missing(reason: str) -> None:
    """Skip locally; fail in CI, where a skipped gate would pass without gating anything."""
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI gate cannot run: {reason}")
    pytest.skip(reason)


def _manifest(repo_root: Path) -> tuple[Path, dict[str, Any]]:
    demo = repo_root / "reports" / "demo"
    path = demo / "grid_manifest.json"
    if not path.is_file():
        _missing("reports/demo not generated (vheval tables --grid reports/demo_grid.toml "
                 "--out reports/demo)")
    return demo, json.loads(path.read_text())


def _trained(cell: dict[str, Any]) -> bool:
    """A bundled trained SUM in front of a bundled trained APM (not the untrained ones)."""
    return (cell["sum"].startswith("blip=") and cell["apm"].startswith("bart=")
            and "zeroshot" not in cell["sum"] + cell["apm"])


def _rerun(baseline: Path, out: Path) -> Path:
    manifest = json.loads((baseline / "manifest.json").read_text())
    config = RunConfig.from_mapping({**manifest["config"], "output": str(out),
                                     "progress": False}, source=str(baseline))
    assert config.config_hash() == manifest["config_hash"], "the rerun must be the same config"
    return run(config).run_dir


def _perturbed(run_dir: Path, out: Path) -> Path:
    """A copy whose first half of episodes fail at step 0 (what a broken interpreter or APM
    would do): the gate must flag it."""
    shutil.copytree(run_dir, out)
    lines = (out / "records.jsonl").read_text().splitlines()
    ids = sorted({json.loads(x)["episode_id"] for x in lines})
    broken = set(ids[: len(ids) // 2])
    rows = []
    for line in lines:
        rec = json.loads(line)
        if rec["episode_id"] in broken:
            rec = copy.deepcopy(rec)
            rec.update(exec_rate=0.0, executable=False, success=False, gcr=0.0,
                       first_failed_step=0, error_category="precondition:not_close",
                       failure_stage="execution")
        rows.append(json.dumps(rec))
    (out / "records.jsonl").write_text("\n".join(rows) + "\n")
    return out


def test_ci_environment_has_the_shared_data() -> None:
    if not SHARED.is_dir():
        _missing(f"../shared/virtualhome not found at {SHARED} (CI checks it out beside the "
                 "repository)")
    assert (SHARED / "reference_verdicts.jsonl").is_file() or any(SHARED.iterdir())


@pytest.mark.slow
@pytest.mark.java
def test_demo_runs_reproduce_the_committed_baseline(
        repo_root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    if shutil.which("java") is None:
        _missing("java not found: METEOR (and SPICE) cannot be scored")
    demo, manifest = _manifest(repo_root)
    monkeypatch.chdir(repo_root)  # checkpoint specs are relative to the repository root
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))  # nothing reused from elsewhere
    cells = manifest["cells"]
    chosen = [next(c for c in cells if (c["sum"], c["apm"]) == ("oracle", "retrieval")),
              next(c for c in cells if _trained(c))]
    for i, cell in enumerate(chosen):
        baseline = demo / cell["run_dir"]
        current = _rerun(baseline, tmp_path / f"current{i}")
        base_scores = json.loads((baseline / "scores.json").read_text())
        cur_scores = json.loads((current / "scores.json").read_text())
        if i == 1:
            meteor = [r for r in cur_scores["rows"] if r["metric"] == "METEOR"]
            assert meteor and all(r["value"] is not None for r in meteor), "METEOR unscored"
        # the same code on the same data reproduces the baseline exactly
        assert cur_scores["rows"] == base_scores["rows"], f"{cell['run_dir']} moved"
        result = compare_runs(baseline, current, n_resamples=2000)
        assert result.ok and result.paired, result.regressions
        assert all(r.delta == 0 for r in result.rows if r.delta is not None)
    # the gate can fail: a run whose first half of episodes breaks is flagged
    baseline = demo / chosen[0]["run_dir"]
    broken = _perturbed(baseline, tmp_path / "broken")
    flagged = compare_runs(baseline, broken, metrics=["exec_rate", "executable"],
                           n_resamples=2000)
    assert not flagged.ok
    assert {(r.metric, r.env) for r in flagged.regressions} >= {("exec_rate", "all")}

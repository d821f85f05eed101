"""Every number of the committed reports is checkable from the committed run records.

``reports/demo`` and ``reports/vh7`` commit their run directories (``runs/<name>/``: manifest,
records.jsonl, scores.json). Two checks:

- ``vheval report`` on those runs (in the grid manifest's order, from the repository root as
  ``vheval tables`` ran) writes every committed table, ``tidy.csv`` and ``report.md`` byte for
  byte again;
- a sample of execution cells recomputed from ``records.jsonl`` alone (``json`` and arithmetic:
  no vheval import) equals the per-run values of ``tidy.csv`` and the mean ± std across trials
  printed in ``report.md``.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest

REPORTS = ("demo", "vh7")
#: execution metrics recomputed from the records (fractions; tables print x100)
METRICS = ("exec_rate", "executable", "success")


def _report(repo_root: Path, name: str) -> tuple[Path, dict[str, Any]]:
    out = repo_root / "reports" / name
    manifest = out / "grid_manifest.json"
    if not manifest.is_file() or not (out / "runs").is_dir():
        if name == "demo" and os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"reports/{name} or its runs/ are not committed")
        # vh7 needs the trained ckpt-vh7/ checkpoints (scripts/build_vh7.sh) to regenerate
        pytest.skip(f"reports/{name} is not committed with its runs/")
    return out, json.loads(manifest.read_text(encoding="utf-8"))


def _runs(out: Path, manifest: dict[str, Any]) -> list[Path]:
    return [out / c["run_dir"] for c in manifest["cells"]]


@pytest.mark.slow
@pytest.mark.parametrize("name", REPORTS)
def test_vheval_report_on_the_committed_runs_reproduces_the_report(
        repo_root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    from vheval.report import write_report

    out, manifest = _report(repo_root, name)
    monkeypatch.chdir(repo_root)  # tidy.csv names each run by its path from the root
    runs = [r.relative_to(repo_root) for r in _runs(out, manifest)]
    title = manifest["grid"].get("title") or _grid_title(repo_root, manifest)
    fresh = tmp_path / name
    result = write_report(runs, fresh, title=title, formats=("latex", "md", "csv"))
    written = sorted(p.relative_to(fresh) for p in fresh.rglob("*") if p.is_file())
    assert written and result.files
    for rel in written:
        committed = out / rel
        assert committed.is_file(), f"reports/{name}/{rel} is written but not committed"
        assert (fresh / rel).read_bytes() == committed.read_bytes(), f"reports/{name}/{rel}"


def _grid_title(repo_root: Path, manifest: dict[str, Any]) -> str:
    import tomllib

    grid = Path(manifest["grid"]["path"])
    doc = tomllib.loads((grid if grid.is_absolute() else repo_root / grid)
                        .read_text(encoding="utf-8"))
    return str(doc.get("title", f"vheval tables: {doc.get('name')}"))


# -- recomputed from the raw records -----------------------------------------------------------


def _records(run: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (run / "records.jsonl").read_text(
        encoding="utf-8").splitlines() if line.strip()]


def _value(recs: list[dict[str, Any]], metric: str) -> float:
    """An execution metric over records: the mean; success ``null`` (unknown goal) counts 0."""
    if metric == "executable":
        return sum(1.0 for r in recs if r["executable"]) / len(recs)
    if metric == "success":
        return sum(1.0 for r in recs if r["success"] is True) / len(recs)
    return sum(float(r[metric]) for r in recs) / len(recs)


def _mean_std(values: list[float]) -> tuple[float, float]:
    mean = sum(values) / len(values)
    if len(values) < 2:
        return mean, 0.0
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))


def _config(spec: str) -> str:
    """``bart=DIR/seed-2`` -> ``bart=DIR/seed-*`` (the trials of one configuration)."""
    return re.sub(r"/seed-\d+$", "/seed-*", spec)


@pytest.mark.parametrize("name", REPORTS)
def test_cells_recomputed_from_the_records_match(repo_root: Path, name: str) -> None:
    out, manifest = _report(repo_root, name)
    tidy: dict[tuple[str, str, str], float] = {}
    with (out / "tidy.csv").open(encoding="utf-8", newline="") as fh:
        for row in csv.DictReader(fh):
            if row["target"] == "execution" and row["split"] == "all" and row["value"]:
                tidy[(row["run"], row["env"], row["metric"])] = float(row["value"])
    trials: dict[tuple[str, str], list[Path]] = defaultdict(list)
    for cell in manifest["cells"]:
        trials[(_config(cell["sum"]), _config(cell["apm"]))].append(out / cell["run_dir"])
    markdown = (out / "report.md").read_text(encoding="utf-8")
    checked = 0
    for runs in trials.values():
        per_trial: dict[tuple[str, str], list[float]] = defaultdict(list)
        for run in runs:
            recs = _records(run)
            by_env: dict[str, list[dict[str, Any]]] = defaultdict(list)
            for rec in recs:
                by_env[rec["env_id"]].append(rec)
            key = str(run.relative_to(repo_root))
            for metric in METRICS:
                envs = {env: _value(rs, metric) for env, rs in by_env.items()}
                for env, value in envs.items():
                    assert abs(tidy[(key, env, metric)] - value) <= 1e-12, (key, env, metric)
                    per_trial[(env, metric)].append(value)
                assert abs(tidy[(key, "all", metric)] - _value(recs, metric)) <= 1e-12
                per_trial[("Average", metric)].append(sum(envs.values()) / len(envs))
                checked += len(envs) + 1
        if len(runs) < 2:
            continue
        # what Table 1 prints for the configuration (execution rate per environment and its
        # Average): mean ± sample std across its trials
        for (_, metric), values in per_trial.items():
            if metric != "exec_rate":
                continue
            mean, std = _mean_std(values)
            if std < 5e-5:  # identical trials print without ±
                continue
            shown = rf"{100 * mean:.2f}\s*(?:±|\$\\pm\$)\s*{100 * std:.2f}"
            assert re.search(shown, markdown), (runs[0], metric, shown)
    assert checked > 0

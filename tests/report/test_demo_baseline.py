"""The committed ``reports/demo`` baseline (the CI gate's reference) is complete and readable."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vheval.report import compare_runs, load_frame


def _demo(repo_root: Path) -> Path:
    demo = repo_root / "reports" / "demo"
    if not (demo / "grid_manifest.json").is_file():
        pytest.skip("reports/demo not generated (vheval tables --grid reports/demo_grid.toml "
                    "--out reports/demo)")
    return demo


def test_manifest_lists_complete_runs(repo_root: Path) -> None:
    demo = _demo(repo_root)
    manifest = json.loads((demo / "grid_manifest.json").read_text())
    runs = [demo / c["run_dir"] for c in manifest["cells"]]
    assert runs and all((r / "records.jsonl").is_file() and (r / "scores.json").is_file()
                        for r in runs)
    for name in manifest["files"]:
        assert (demo / name).is_file(), name
    frame = load_frame(runs)
    assert set(frame["apm"]) == {c["apm"] for c in manifest["cells"]}
    assert compare_runs(runs[0], runs[0], n_resamples=200).ok

"""The committed ``reports/demo`` baseline (the CI gate's reference) is complete and readable."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vheval.report import compare_runs, load_frame
from vheval.report.frame import split_trial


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
    # trials DIR/seed-N of one configuration pool into one DIR/seed-* row
    assert set(frame["apm"]) == {split_trial(c["apm"])[0] for c in manifest["cells"]}
    assert set(frame["trial"]) == {c["trial"] or "" for c in manifest["cells"]}
    same = compare_runs(runs[0], runs[0], n_resamples=200)
    assert same.rows and all(r.verdict in ("same", "n/a") for r in same.rows)
    assert all(r.delta == 0 for r in same.rows if r.delta is not None)


def test_committed_grid_manifest_agrees_with_the_grid_file(repo_root: Path) -> None:
    """Issue 10, item 11: the committed manifest describes the committed grid, and no
    committed run records a modified (``-dirty``) source tree."""
    import hashlib

    from vheval.report.grid import load_grid

    demo = _demo(repo_root)
    manifest = json.loads((demo / "grid_manifest.json").read_text())
    grid = repo_root / "reports" / "demo_grid.toml"
    assert manifest["grid"]["sha256"] == hashlib.sha256(grid.read_bytes()).hexdigest(), (
        "reports/demo_grid.toml changed since reports/demo was generated: regenerate it")
    spec = load_grid(grid)
    assert manifest["grid"]["axes"] == [{k: list(v) for k, v in a.items()} for a in spec.axes]
    for cell in manifest["cells"]:
        run_manifest = json.loads((demo / cell["run_dir"] / "manifest.json").read_text())
        commit = run_manifest.get("git_commit") or ""
        assert not commit.endswith("-dirty"), f"{cell['run_dir']} records {commit}"

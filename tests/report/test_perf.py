"""Reporting a 7 env x 9 config x 3 seed grid from run directories takes seconds (no scoring)."""

from __future__ import annotations

import time
from pathlib import Path

from vheval.report import write_report
from vheval.report.compare import compare_runs

ENVS = tuple(f"env{i}" for i in range(1, 8))
CONFIGS = [(s, a, o) for s in ("oracle", "blip", "git") for a, o in
           (("retrieval", "il"), ("bart", "il"), ("bart", "reinforce"))]


def test_grid_report_in_seconds(make_run, tmp_path: Path) -> None:
    runs = [make_run(f"{s}-{a}-{o}", sum=s, apm=a, objective=o, envs=ENVS, seeds=(0, 1, 2),
                     episodes_per_env=10, seed=i) for i, (s, a, o) in enumerate(CONFIGS)]
    start = time.perf_counter()
    result = write_report(runs, tmp_path / "out")
    elapsed = time.perf_counter() - start
    assert len(result.tables) >= 6
    html = (tmp_path / "out" / "report.html").read_text()
    assert html.count('<details class="episode"') == 9 * 7 * 10 * 3
    assert elapsed < 10.0, f"report took {elapsed:.2f} s"
    start = time.perf_counter()
    compare_runs(runs[0], runs[0], n_resamples=10_000)
    assert time.perf_counter() - start < 10.0

"""Reporting a 7 env x 9 config x 3 seed grid from run directories: every episode reaches the page.

No wall-clock bound here (timed unit tests flake on a loaded machine and are not where speed
targets live); the grid's speed is measured by ``vheval bench grid``.
"""

from __future__ import annotations

from pathlib import Path

from vheval.report import write_report

ENVS = tuple(f"env{i}" for i in range(1, 8))
CONFIGS = [(s, a, o) for s in ("oracle", "blip", "git") for a, o in
           (("retrieval", "il"), ("bart", "il"), ("bart", "reinforce"))]


def test_grid_report_at_paper_scale(make_run, tmp_path: Path) -> None:
    runs = [make_run(f"{s}-{a}-{o}", sum=s, apm=a, objective=o, envs=ENVS, seeds=(0, 1, 2),
                     episodes_per_env=10, seed=i) for i, (s, a, o) in enumerate(CONFIGS)]
    result = write_report(runs, tmp_path / "out", max_episodes=2000)
    assert len(result.tables) >= 6
    html = (tmp_path / "out" / "report.html").read_text()
    assert html.count('<details class="episode"') == 9 * 7 * 10 * 3


def test_episode_cap_is_shared_by_every_run(make_run, tmp_path: Path) -> None:
    """Over the cap, each run lists its first ``cap // runs`` records: every trial appears."""
    runs = [make_run(f"r{i}", apm=f"apm{i}", envs=ENVS[:2], seeds=(0,), episodes_per_env=5,
                     seed=i) for i in range(3)]
    write_report(runs, tmp_path / "out", formats=["html"], max_episodes=7)
    html = (tmp_path / "out" / "report.html").read_text()
    assert html.count('<details class="episode"') == 3 * (7 // 3)
    for i in range(3):
        assert html.count(f'data-search="apm{i} ') == 7 // 3
    assert "Showing 6 of 30 records: the first 2 of each run" in html

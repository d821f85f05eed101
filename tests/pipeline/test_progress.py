"""Status on a terminal (scoring phase, grid cell i of N); silence when stderr is not one."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from rich.console import Console

from vheval.pipeline import progress
from vheval.pipeline.progress import announce, phase
from vheval.report.grid import run_grid

from ..report.test_grid import GRID, Recorder


def _console(tty: bool) -> tuple[Console, io.StringIO]:
    buf = io.StringIO()
    return Console(file=buf, force_terminal=tty, width=100, color_system=None), buf


def test_phase_says_what_runs_and_how_long_on_a_terminal() -> None:
    con, buf = _console(True)
    with phase("scoring 40 records (text metrics, execution)...", console=con):
        pass
    assert "scoring 40 records (text metrics, execution): done in" in buf.getvalue()


@pytest.mark.parametrize(("tty", "enabled"), [(False, True), (True, False)])
def test_phase_and_announce_are_quiet_off_a_terminal_or_disabled(tty: bool,
                                                                 enabled: bool) -> None:
    con, buf = _console(tty)
    with phase("scoring...", console=con, enabled=enabled):
        announce("grid cell 1 of 2: x", console=con, enabled=enabled)
    assert buf.getvalue() == ""


def test_phase_ends_cleanly_when_its_block_fails() -> None:
    con, buf = _console(True)
    with pytest.raises(RuntimeError), phase("scoring...", console=con):
        raise RuntimeError("boom")
    assert "done in" not in buf.getvalue()


@pytest.mark.parametrize("tty", [True, False])
def test_grid_names_each_cell_on_a_terminal(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            tty: bool) -> None:
    con, buf = _console(tty)
    monkeypatch.setattr(progress, "_STDERR", con)
    grid = tmp_path / "grid.toml"
    grid.write_text(GRID.replace('apm = ["retrieval", "gold"]',
                                 'apm = ["retrieval", "gold"]\nregime = ["fine-tuned"]'))
    result = run_grid(grid, tmp_path / "out", runner=Recorder())
    lines = [ln for ln in buf.getvalue().splitlines() if ln.startswith("grid cell")]
    if not tty:
        assert lines == []
        return
    assert len(lines) == len(result.cells) == 8
    for i, (line, cell) in enumerate(zip(lines, result.cells, strict=True), 1):
        assert line == f"grid cell {i} of 8: {cell.config.name or cell.run_dir.name}"


@pytest.mark.java
def test_a_run_shows_its_scoring_phase_on_a_terminal(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.pipeline import RunConfig, run

    con, buf = _console(True)
    monkeypatch.setattr(progress, "_STDERR", con)
    run(RunConfig(sum="oracle", apm="retrieval", output=tmp_path / "run", limit=2,
                  metrics=("Bleu_1", "ROUGE_L"), cache=False))
    assert "scoring 2 records (text metrics, execution): done in" in buf.getvalue()


def test_rate_and_eta_show_when_one_batch_takes_minutes() -> None:
    """Base-size models advance the bar once per batch, minutes apart: the bar still shows
    episodes/s and an ETA from the run so far (rich's 30 s window showed neither)."""
    from rich.progress import Progress

    now = [0.0]
    bar = Progress(progress._RateColumn(), progress._EtaColumn(), get_time=lambda: now[0],
                   disable=True)
    task_id = bar.add_task("episodes", total=24)
    task = bar.tasks[0]
    assert str(progress._RateColumn().render(task)) == "-- ep/s"
    now[0] = 400.0
    bar.advance(task_id, 16)
    assert str(progress._RateColumn().render(task)) == "0.04 ep/s"
    assert str(progress._EtaColumn().render(task)) == "0:03:20"  # 8 left at 16/400 s

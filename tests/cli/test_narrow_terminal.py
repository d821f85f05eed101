"""On an 80-column terminal nothing a user needs is cut: paths, metric names and intervals."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from rich.console import Console
from vheval_cli.doctor_cmd import render_checks
from vheval_cli.report_cmd import comparison_tables

from vheval.doctor import Check
from vheval.report import compare_runs

RUNS = Path(__file__).resolve().parents[2] / "reports" / "demo" / "runs"


def _render(parts: list, width: int, *, soft_wrap: bool = False) -> str:
    buf = io.StringIO()
    con = Console(width=width, file=buf, force_terminal=False, color_system=None)
    for part in parts:
        con.print(part, soft_wrap=soft_wrap, highlight=False)
    return buf.getvalue()


LONG = ("/home/someone/projects/vheval/.venv/lib/python3.11/site-packages/pycocoevalcap/"
        "tokenizer/stanford-corenlp-3.4.1.jar")


@pytest.mark.parametrize("width", [60, 80, 100])
def test_doctor_paths_are_whole_on_a_narrow_terminal(width: int) -> None:
    checks = [Check("jar stanford-corenlp-3.4.1.jar", "ok", LONG),
              Check("SPICE (CoreNLP 3.6.0)", "optional", "Stanford CoreNLP 3.6.0 jars not "
                    "installed", "vheval setup spice  (or export VHEVAL_CORENLP_DIR=/dir/x)")]
    out = _render(render_checks(checks, width=width), width, soft_wrap=True)
    assert LONG in out and "VHEVAL_CORENLP_DIR=/dir/x)" in out and "…" not in out


def test_doctor_table_on_a_wide_terminal_folds_instead_of_cutting() -> None:
    out = _render(render_checks([Check("jar", "ok", LONG)], width=120), 120)
    assert "…" not in out
    detail = "".join(line.split("│")[3].strip() for line in out.splitlines()
                     if line.count("│") == 5)  # the detail column's folded pieces, in order
    assert LONG in detail


@pytest.mark.parametrize("width", [80, 140])
def test_compare_intervals_and_metrics_are_whole(width: int) -> None:
    runs = sorted(RUNS.iterdir())
    base = next(r for r in runs if "seed_0" in r.name and r.name.startswith("demo-blip_b"))
    cur = next(r for r in runs if "retrieval" in r.name and r.name.startswith("demo-blip_b"))
    result = compare_runs(base, cur, metrics=["exec_rate",
                                              "execution.failure_stage:execution"])
    out = _render(comparison_tables(result, width=width), width)
    assert "…" not in out
    assert all(len(line) <= width for line in out.splitlines())
    for row in result.rows:
        if row.low is not None:
            assert f"[{row.low * 100:+.2f}, {row.high * 100:+.2f}]" in out
    assert "failure_stage:execution" in out

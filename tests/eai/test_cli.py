"""``vheval eai evaluate``: eai-eval's layout in and out, both evaluations, exit 2 on bad input."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner
from vheval_cli.app import get_app

PLAN = ('{"WALK": ["dining_room", 201], "WALK": ["food_food", 1000], '
        '"FIND": ["food_food", 1000], "GRAB": ["food_food", 1000], "FIND": ["freezer", 289], '
        '"OPEN": ["freezer", 289], "PUTIN": ["food_food", 1000, "freezer", 289]}')


def _inputs(tmp: Path, records: list[dict[str, str]]) -> Path:
    d = tmp / "in" / "virtualhome" / "action_sequencing"
    d.mkdir(parents=True)
    (d / "m1_outputs.json").write_text(json.dumps(records, indent=1))
    return tmp / "in"


def test_evaluate_writes_eais_files_and_the_corrected_ones(shared_vh: Path, tmp_path: Path
                                                          ) -> None:
    src = _inputs(tmp_path, [{"identifier": "152_2", "llm_output": PLAN},
                             {"identifier": "1027_2", "llm_output": '{"SLEEP": []}'}])
    out = tmp_path / "out"
    res = CliRunner().invoke(get_app(), ["eai", "evaluate", "--llm-response-path", str(src),
                                         "--output-dir", str(out), "--data", str(shared_vh)])
    assert res.exit_code == 0, res.output
    d = out / "virtualhome" / "evaluate_results" / "action_sequencing" / "m1"
    summary = json.loads((d / "summary.json").read_text())
    assert summary["trajectory_evaluation"]["execution_success_rate"] == 50.0
    assert summary["goal_evaluation"]["task_success_rate"] == 0.0  # the gold shortcut
    assert "152_2" not in json.loads((d / "error_info.json").read_text())
    fixed = json.loads((d / "vheval_corrected" / "summary.json").read_text())
    assert fixed["goal_evaluation"]["task_success_rate"] == 50.0
    diffs = [json.loads(x) for x in (d / "differences.jsonl").read_text().splitlines()]
    assert {x["identifier"] for x in diffs} == {"152_2", "1027_2"}
    assert "m1" in res.output and "EAI" in res.output


def test_an_unknown_identifier_is_exit_2_naming_file_and_line(shared_vh: Path,
                                                              tmp_path: Path) -> None:
    src = _inputs(tmp_path, [{"identifier": "152_2", "llm_output": PLAN},
                             {"identifier": "9999_9", "llm_output": PLAN}])
    res = CliRunner().invoke(get_app(), ["eai", "evaluate", "--llm-response-path", str(src),
                                         "--output-dir", str(tmp_path / "out"),
                                         "--data", str(shared_vh)])
    assert res.exit_code == 2
    flat = res.output.replace("\n", "")
    assert "m1_outputs.json:6:" in flat and "9999_9" in flat  # the record's opening line

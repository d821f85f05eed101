"""Issue 22 items 5 and 6: ``vheval compare`` reads exactly the paths it is given, and every
reader of a run directory (report, compare, tables, run on resume) validates records with one
function (``vheval.pipeline.records``): a mismatch is exit 2 naming file and line."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from tests.adversarial.conftest import copy_run, invoke
from vheval.errors import DataError
from vheval.pipeline.records import check_records, episode_set_digest
from vheval.pipeline.rundir import RunDir

BASE = "oracle-retrieval-open"
GOLD = "oracle-gold-open"


def _lines(run: Path) -> list[str]:
    return (run / "records.jsonl").read_text(encoding="utf-8").splitlines()


def _write_lines(run: Path, lines: list[str]) -> None:
    (run / "records.jsonl").write_text("".join(x + "\n" for x in lines), encoding="utf-8")


def _edit(run: Path, index: int, **fields: Any) -> None:
    lines = _lines(run)
    rec = json.loads(lines[index])
    rec.update(fields)
    lines[index] = json.dumps(rec)
    _write_lines(run, lines)


# ------------------------------------------------------------------ item 5: paths are paths

def test_an_existing_path_with_glob_characters_is_that_path(tmp_path: Path) -> None:
    """`exp[1]` and `exp1` both exist: `compare 'exp[1]' base` reads exp[1], never exp1."""
    base = copy_run(BASE, tmp_path)
    bracket = tmp_path / "exp[1]"
    shutil.copytree(base, bracket)
    other = tmp_path / "exp1"
    shutil.copytree(copy_run(GOLD, tmp_path / "g"), other)
    res = invoke(["compare", bracket, base, "--metric", "exec_rate"], code=0,
                 inputs=[bracket, other, base])
    assert f"baseline (1 run read): {bracket}" in res.stdout
    assert str(other) not in res.stdout
    assert "improved" not in res.stdout  # a run against its own copy


def test_a_comma_in_a_directory_name_is_not_a_list(tmp_path: Path) -> None:
    base = copy_run(BASE, tmp_path)
    comma = tmp_path / "v1,2"
    shutil.copytree(base, comma)
    res = invoke(["compare", comma, base, "--metric", "exec_rate"], code=0, inputs=[comma])
    assert f"baseline (1 run read): {comma}" in res.stdout
    # and a comma list of two real runs is one path that does not exist, not two trials
    invoke(["compare", f"{base},{comma}", base], code=2, message="no such run directory")


def test_trials_need_the_explicit_flag_and_an_ambiguous_pattern_is_refused(
        tmp_path: Path) -> None:
    base = copy_run(BASE, tmp_path)
    bracket = tmp_path / "exp[1]"
    shutil.copytree(base, bracket)
    shutil.copytree(base, tmp_path / "exp1")
    invoke(["compare", "--trials", bracket, base], code=2, message="ambiguous")
    invoke(["compare", "--trials", tmp_path / "nothing-*", base], code=2,
           message="matches no run directory")


def test_a_side_never_pools_different_configurations(tmp_path: Path) -> None:
    """`'base,gold_node'` once gave a baseline success of mean(30, 100)."""
    base = copy_run(BASE, tmp_path / "t")
    copy_run(GOLD, tmp_path / "t")
    invoke(["compare", "--trials", tmp_path / "t" / "*", base], code=2,
           message="different configurations")


def test_the_same_run_twice_on_one_side_is_refused(tmp_path: Path) -> None:
    from vheval.errors import ConfigError
    from vheval.report.compare import compare_runs

    base = copy_run(BASE, tmp_path)
    with pytest.raises(ConfigError, match="given twice"):
        compare_runs([base, base / "."], base)


@pytest.mark.parametrize(("key", "a", "b"), [("semantics", "vh-dataset", "vh-current"),
                                             ("mode", "open", "closed"),
                                             ("benchmark", "demo", "vh7")])
def test_compare_refuses_what_report_refuses(tmp_path: Path, key: str, a: str,
                                             b: str) -> None:
    base = copy_run(BASE, tmp_path / "a")
    other = copy_run(BASE, tmp_path / "b")
    for name in ("scores.json", "manifest.json"):
        obj = json.loads((other / name).read_text())
        obj["config"][key] = b
        (other / name).write_text(json.dumps(obj))
    invoke(["compare", base, other], code=2, message="not comparable", inputs=[base, other])


# ------------------------------------------------------ item 6: one validator for every reader

def test_duplicated_lines_are_refused_by_compare_and_report(tmp_path: Path) -> None:
    """Five duplicated lines once moved exec_rate "all" from 97.50 to 93.33."""
    base = copy_run(BASE, tmp_path / "a")
    cur = copy_run(BASE, tmp_path / "b")
    lines = _lines(cur)
    _write_lines(cur, lines + lines[:5])
    msg = "recorded twice"
    invoke(["compare", base, cur], code=2, message=msg, inputs=[base, cur])
    invoke(["compare", cur, base], code=2, message=msg)
    out = tmp_path / "rep"
    invoke(["report", cur, "--out", out], code=2, message=msg, outputs=[out])
    assert f"records.jsonl:{len(lines) + 1}" in invoke(
        ["compare", base, cur], code=2).stderr.replace("\n", "")


@pytest.mark.parametrize(("field", "value", "message"), [
    ("exec_rate", 50.0, "exec_rate must be a number in [0, 1]"),
    ("exec_rate", -0.5, "exec_rate must be a number in [0, 1]"),
    ("gcr", 2, "gcr must be a number in [0, 1]"),
    ("success", 1, "success must be true or false"),
    ("executable", "yes", "executable must be true or false"),
    ("first_failed_step", -3, "first_failed_step"),
])
def test_values_out_of_range_are_refused(tmp_path: Path, field: str, value: Any,
                                         message: str) -> None:
    """One exec_rate of 50.0 once gave "all" 250.00 and the verdict "same"."""
    base = copy_run(BASE, tmp_path / "a")
    cur = copy_run(BASE, tmp_path / "b")
    _edit(cur, 3, **{field: value})
    res = invoke(["compare", base, cur], code=2, message=message, inputs=[base, cur])
    assert "records.jsonl:4" in res.stderr.replace("\n", "")
    invoke(["report", cur, "--out", tmp_path / "rep"], code=2, message=message)


def test_non_finite_values_are_refused_naming_the_line(tmp_path: Path) -> None:
    cur = copy_run(BASE, tmp_path / "b")
    lines = _lines(cur)
    lines[2] = lines[2].replace('"exec_rate":1.0', '"exec_rate":NaN', 1)
    assert "NaN" in lines[2]
    _write_lines(cur, lines)
    res = invoke(["report", cur, "--out", tmp_path / "rep"], code=2, message="finite")
    assert "records.jsonl:3" in res.stderr.replace("\n", "")


def test_records_must_be_the_manifest_episode_set(tmp_path: Path) -> None:
    base = copy_run(BASE, tmp_path / "a")
    cur = copy_run(BASE, tmp_path / "b")
    _write_lines(cur, _lines(cur)[:-1])  # one record removed after the run
    invoke(["compare", base, cur], code=2, message="its manifest.json says the run scored 12")
    invoke(["report", cur, "--out", tmp_path / "rep"], code=2, message="manifest.json")


def test_a_replaced_episode_is_caught_by_the_episodes_digest(tmp_path: Path) -> None:
    cur = copy_run(BASE, tmp_path / "b")
    recs = [json.loads(x) for x in _lines(cur)]
    manifest = json.loads((cur / "manifest.json").read_text())
    manifest["episodes_digest"] = episode_set_digest(
        (str(r["episode_id"]), r["seed"]) for r in recs)
    (cur / "manifest.json").write_text(json.dumps(manifest))
    invoke(["report", cur, "--out", tmp_path / "ok"], code=0)
    _edit(cur, 0, episode_id="env1/somewhere_else")
    invoke(["report", cur, "--out", tmp_path / "rep"], code=2, message="episodes_digest")


def test_resume_refuses_duplicated_records(tmp_path: Path) -> None:
    run = copy_run(BASE, tmp_path)
    lines = _lines(run)
    _write_lines(run, [*lines, lines[0]])
    manifest = json.loads((run / "manifest.json").read_text())
    with RunDir(run, manifest["config_hash"]) as rd, \
            pytest.raises(DataError, match="recorded twice") as info:
        rd.finished()
    assert info.value.line == len(lines) + 1


def test_the_validator_alone() -> None:
    good = {"episode_id": "e", "env_id": "env1", "seed": 0, "exec_rate": 1.0, "gcr": None,
            "success": None, "executable": True}
    assert list(check_records([(1, good)], "r.jsonl")) == [good]
    for bad in ({**good, "seed": True}, {**good, "episode_id": {"a": 1}},
                {**good, "exec_rate": float("inf")}, {**good, "env_id": 3}):
        with pytest.raises(DataError):
            list(check_records([(1, bad)], "r.jsonl"))
    manifest = {"status": "complete", "n_records": 2}
    with pytest.raises(DataError, match="says the run scored 2"):
        list(check_records([(1, good)], "r.jsonl", manifest))
    # an unfinished run's manifest fixes no episode set yet
    assert len(list(check_records([(1, good)], "r.jsonl", {"status": "running"}))) == 1

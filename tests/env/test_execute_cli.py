"""``vheval execute`` / ``vheval check`` / ``vheval bench interpreter`` (CliRunner)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app

runner = CliRunner()
_KEYS = {"line", "id", "executable", "first_failed_step", "error_category", "error", "n_steps",
         "exec_rate", "success", "gcr", "semantics", "id_mode"}


@pytest.fixture()
def scene1_file(shared_vh: Path) -> Path:
    return shared_vh / "example_graphs" / "TrimmedTestScene1_graph.json"


def test_execute_reports_bad_lines_without_aborting(tmp_path: Path, scene1_file: Path,
                                                    scene_graphs: dict[int, Any]) -> None:
    wrapped = tmp_path / "init_and_final.json"
    wrapped.write_text(json.dumps({"init_graph": scene_graphs[1], "final_graph": {}}))
    lines = [
        json.dumps({"id": "ok", "program_text": "[WALK] <computer> (1.417)\n"
                    "[SWITCHON] <computer> (1.417)", "graph": str(scene1_file),
                    "goal": {"actions": [], "goal": [{"id": 417, "class_name": "computer",
                                                      "state": "ON"}]}}),
        "{not json",
        json.dumps({"id": "nograph", "program_text": "[WALK] <bedroom> (1.67)",
                    "graph": str(tmp_path / "missing.json")}),
        json.dumps({"id": "wrapped", "program_text": "[GRAB] <chair> (1.103)",
                    "graph": "init_and_final.json"}),
    ]
    inp, out = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    inp.write_text("\n".join(lines) + "\n")
    result = runner.invoke(app, ["execute", "--input", str(inp), "--output", str(out)])
    assert result.exit_code == 0, result.output
    rows = [json.loads(x) for x in out.read_text().splitlines()]
    assert [r["id"] for r in rows] == ["ok", None, "nograph", "wrapped"]
    assert [r["line"] for r in rows] == [1, 2, 3, 4]
    assert all(set(r) == _KEYS for r in rows)
    assert "input line 2 is not JSON" in rows[1]["error"]
    assert rows[0]["executable"] is True and rows[0]["success"] is True and rows[0]["gcr"] == 1.0
    assert rows[1]["error_category"] == rows[2]["error_category"] == "input_error"
    assert rows[3]["first_failed_step"] == 0
    assert rows[3]["error_category"] == "precondition:not_found"
    again = tmp_path / "out2.jsonl"
    result = runner.invoke(app, ["execute", "--input", str(inp), "--output", str(again),
                                 "--semantics", "vh-current", "--jobs", "2"])
    assert result.exit_code == 0, result.output
    rows2 = [json.loads(x) for x in again.read_text().splitlines()]
    assert rows2[3]["error_category"] == "precondition:not_close"


def test_execute_grounds_script_ids_with_equivalence(tmp_path: Path, scene1_file: Path,
                                                    shared_vh: Path) -> None:
    inp, out = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    inp.write_text(json.dumps({"id": 1, "program_text": "[WALK] <tv> (1)\n[SWITCHON] <tv> (1)",
                               "graph": str(scene1_file)}) + "\n")
    eq = shared_vh / "resources" / "class_name_equivalence.json"
    cls = ["--id-mode", "class"]
    assert runner.invoke(app, ["execute", "--input", str(inp), "--output", str(out), *cls]
                         ).exit_code == 0
    assert json.loads(out.read_text())["error_category"] == "hallucinated_object"
    assert runner.invoke(app, ["execute", "--input", str(inp), "--output", str(out), *cls,
                               "--equivalence", str(eq)]).exit_code == 0
    row = json.loads(out.read_text())
    assert row["executable"] is True and row["id_mode"] == "class"


@pytest.mark.parametrize("semantics", ["vh-dataset", "vh-current"])
def test_execute_reads_bare_ids_as_node_ids_by_default(tmp_path: Path, scene1_file: Path,
                                                       semantics: str) -> None:
    # issue 11: EAI writes (node_id); node 417 is the computer, 170 another computer (off)
    inp, out = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    text = "[WALK] <computer> (417)\n[SWITCHON] <computer> (417)"
    inp.write_text(json.dumps({"id": 1, "program_text": text, "graph": str(scene1_file)}) + "\n")
    assert runner.invoke(app, ["execute", "--input", str(inp), "--output", str(out),
                               "--semantics", semantics]).exit_code == 0
    row = json.loads(out.read_text())
    assert row["id_mode"] == "node" and row["semantics"] == semantics
    assert row["executable"] is True, row
    # an instance number: node mode reads node 1 (a room, no switch), class mode the 1st computer
    text = "[WALK] <computer> (1)\n[SWITCHON] <computer> (1)"
    inp.write_text(json.dumps({"id": 2, "program_text": text, "graph": str(scene1_file)}) + "\n")
    got = {}
    for mode in ("node", "class"):
        assert runner.invoke(app, ["execute", "--input", str(inp), "--output", str(out),
                                   "--semantics", semantics, "--id-mode", mode]).exit_code == 0
        row = json.loads(out.read_text())
        got[mode] = (row["executable"], row["first_failed_step"], row["error_category"])
    assert got == {"node": (False, 1, "affordance"), "class": (True, None, None)}


def test_execute_rejects_unknown_semantics(tmp_path: Path) -> None:
    inp = tmp_path / "in.jsonl"
    inp.write_text("")
    result = runner.invoke(app, ["execute", "--input", str(inp), "--output",
                                 str(tmp_path / "o.jsonl"), "--semantics", "vh-1999"])
    assert result.exit_code == 2


def test_check_prints_a_trace_and_highlights_the_failure(tmp_path: Path,
                                                         scene1_file: Path) -> None:
    prog = tmp_path / "p.txt"
    prog.write_text("Title\nDesc\n\n[WALK] <computer> (1.417)\n[GRAB] <computer> (1.417)\n"
                    "[SWITCHON] <computer> (1.417)\n")
    result = runner.invoke(app, ["check", str(prog), "--graph", str(scene1_file)])
    assert result.exit_code == 1
    assert "FAILED" in result.output and "affordance" in result.output
    assert "not run" in result.output and "not executable (step 1)" in result.output
    ok = tmp_path / "ok.txt"
    ok.write_text("[WALK] <computer> (1.417)\n")
    assert runner.invoke(app, ["check", str(ok), "--graph", str(scene1_file)]).exit_code == 0


def test_bench_interpreter_json_fields(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import vheval.bench.interpreter as bench

    fake = {"programs": 2, "median_ms_per_program": 0.1, "ms_per_step": 0.01,
            "median_graph_load_ms": 5.0}
    monkeypatch.setattr(bench, "find_data_root", lambda data: tmp_path)
    monkeypatch.setattr(bench, "run_benchmark", lambda root, **kw: fake)
    result = runner.invoke(app, ["bench", "interpreter", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.output) == fake


def test_find_data_root_prefers_data_then_env(monkeypatch: pytest.MonkeyPatch,
                                             tmp_path: Path) -> None:
    from vheval.bench.interpreter import VERDICT_FILES, find_data_root

    a, b = tmp_path / "a", tmp_path / "b" / "virtualhome"
    for d in (a, b):
        d.mkdir(parents=True)
        (d / VERDICT_FILES["vh-dataset"]).write_text("")
    monkeypatch.setenv("VHEVAL_DATA", str(tmp_path / "b"))
    assert find_data_root(a) == a.resolve()
    assert find_data_root(None) == b.resolve()


def test_bench_without_peer_reports_own_times_and_no_ratio(monkeypatch: pytest.MonkeyPatch,
                                                           shared_vh: Path,
                                                           program_archive: Path) -> None:
    from vheval.bench import peer
    from vheval.bench.interpreter_speed import run_benchmark
    from vheval.errors import ConfigError

    if not program_archive.is_file():
        pytest.skip("program archive not found")

    def absent() -> None:
        raise ConfigError("the peer executor is not installed")

    monkeypatch.setattr(peer, "load_peer", absent)
    r = run_benchmark(shared_vh, repeats=1, limit=2, whole_command=False)
    assert r["peer"] is None and r["programs"] >= 2
    assert r["vheval_median_ms_per_program"] > 0 and r["vheval_median_graph_load_ms"] > 0
    assert r["vheval_median_ms_per_program_interleaved"] > 0
    assert r["core"] in ("compiled", "pure") and r["core_why"]
    assert all(v is None for k, v in r.items() if k.startswith(("ratio_", "peer_")))

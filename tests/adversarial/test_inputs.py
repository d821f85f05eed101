"""Every class of bad input file, for every command that reads one: exit 2, one paragraph."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from .conftest import BAD_JSON, DEMO_RUNS, copy_run, invoke, make_input

CLASSES = sorted(BAD_JSON)


def _good_hyps(tmp_path: Path) -> Path:
    path = tmp_path / "hyps.json"
    path.write_text('{"a": "walk to the kitchen"}', encoding="utf-8")
    return path


@pytest.mark.parametrize("kind", CLASSES)
@pytest.mark.parametrize("side", ["refs", "hyps"])
def test_score(tmp_path: Path, kind: str, side: str) -> None:
    bad = make_input(tmp_path, f"{side}.json", BAD_JSON[kind])
    other = tmp_path / ("hyps.json" if side == "refs" else "refs.json")
    other.write_text('{"a": ["walk to the kitchen"]}' if side == "hyps" else
                     '{"a": "walk to the kitchen"}', encoding="utf-8")
    refs, hyps = (bad, other) if side == "refs" else (other, bad)
    invoke(["score", "--refs", refs, "--hyps", hyps], code=2, inputs=[refs, hyps],
           message=str(bad))


@pytest.mark.parametrize("kind", CLASSES)
def test_report_scores_file(tmp_path: Path, kind: str) -> None:
    run = tmp_path / "run"
    run.mkdir()
    scores = make_input(run, "scores.json", BAD_JSON[kind])
    out = tmp_path / "out"
    target = scores if kind not in ("missing", "directory") else run
    invoke(["report", target, "--out", out], code=2, inputs=[run], outputs=[out])


@pytest.mark.parametrize("kind", CLASSES)
def test_compare_either_side(tmp_path: Path, kind: str) -> None:
    good = next(p for p in sorted(DEMO_RUNS.iterdir()) if "oracle-retrieval" in p.name)
    run = tmp_path / "run"
    run.mkdir()
    scores = make_input(run, "scores.json", BAD_JSON[kind])
    target = scores if kind not in ("missing", "directory") else run
    md = tmp_path / "summary.md"
    invoke(["compare", good, target, "--markdown", md], code=2, inputs=[good, run], outputs=[md])
    invoke(["compare", target, good], code=2, inputs=[good, run])


BAD_RECORDS: dict[str, bytes] = {
    "non_utf8": b'{"schema_version": 1, "episode_id": "e\xff"}\n',
    "malformed_line": b'{"schema_version": 1, "episode_id": "e1", "env_id": "env1", "seed": 0}\n'
                      b'{"schema_version": 1, "episode_id": \n',
    "not_an_object": b"[1, 2]\n",
    "wrong_seed_type": b'{"schema_version": 1, "episode_id": "e1", "env_id": "env1", '
                       b'"seed": "zero"}\n',
    "huge_seed": b'{"schema_version": 1, "episode_id": "e1", "env_id": "env1", '
                 b'"seed": 100000000000000000000000}\n',
    "nan_seed": b'{"schema_version": 1, "episode_id": "e1", "env_id": "env1", "seed": NaN}\n',
    "raw_control_char": b'{"schema_version": 1, "episode_id": "e\x01", "env_id": "env1"}\n',
}


@pytest.mark.parametrize("kind", sorted(BAD_RECORDS))
def test_report_records_file(tmp_path: Path, kind: str) -> None:
    run = copy_run("oracle-retrieval", tmp_path)
    (run / "records.jsonl").write_bytes(BAD_RECORDS[kind])
    out = tmp_path / "out"
    invoke(["report", run, "--out", out, "--format", "html"], code=2, inputs=[run],
           outputs=[out], message="records.jsonl:")


def test_report_shows_a_lone_surrogate_in_a_record_visibly(tmp_path: Path) -> None:
    """A lone surrogate cannot be written as UTF-8: the page shows it as a mark instead."""
    run = copy_run("oracle-retrieval", tmp_path)
    lines = (run / "records.jsonl").read_text(encoding="utf-8").splitlines(keepends=True)
    rec = json.loads(lines[0])
    rec["summary"] = "a lone \ud800 surrogate"
    lines[0] = json.dumps(rec) + "\n"  # ensure_ascii: written as the escape \\ud800
    (run / "records.jsonl").write_text("".join(lines), encoding="utf-8")
    out = tmp_path / "out"
    invoke(["report", run, "--out", out, "--format", "html"], code=0, inputs=[run])
    assert "a lone <span class=\"ctl\" title=\"U+D800 LONE SURROGATE\">⟨U+D800⟩</span> " \
           "surrogate" in (out / "report.html").read_text(encoding="utf-8")


@pytest.mark.parametrize("kind", CLASSES)
def test_render_graph(tmp_path: Path, kind: str) -> None:
    graph = make_input(tmp_path, "graph.json", BAD_JSON[kind])
    out = tmp_path / "obs.png"
    invoke(["render", "--graph", graph, "--out", out], code=2, inputs=[graph], outputs=[out])


BAD_GRAPHS = {
    "duplicate_node_id": {"nodes": [{"id": 1, "class_name": "kitchen", "category": "Rooms"},
                                    {"id": 2, "class_name": "character"},
                                    {"id": 2, "class_name": "cup"}], "edges": []},
    "two_characters": {"nodes": [{"id": 1, "class_name": "kitchen", "category": "Rooms"},
                                 {"id": 2, "class_name": "character"},
                                 {"id": 3, "class_name": "character"}], "edges": []},
    "dangling_edge": {"nodes": [{"id": 1, "class_name": "character"}],
                      "edges": [{"from_id": 1, "relation_type": "INSIDE", "to_id": 99}]},
    "nodes_not_a_list": {"nodes": {"1": "x"}, "edges": []},
    "node_id_nan": {"nodes": [{"id": float("nan"), "class_name": "character"}], "edges": []},
}


@pytest.mark.parametrize("kind", sorted(BAD_GRAPHS))
def test_render_malformed_graph(tmp_path: Path, kind: str) -> None:
    graph = tmp_path / "graph.json"
    graph.write_text(json.dumps(BAD_GRAPHS[kind]), encoding="utf-8")
    out = tmp_path / "obs.png"
    invoke(["render", "--graph", graph, "--out", out], code=2, inputs=[graph], outputs=[out])


@pytest.mark.parametrize("kind", ["missing", "directory", "empty", "non_utf8", "malformed_json",
                                  "wrong_type_list"])
def test_data_info_and_build(tmp_path: Path, kind: str) -> None:
    data = make_input(tmp_path, "data.zip", BAD_JSON[kind])
    invoke(["data", "info", "--data", data], code=2, inputs=[data])
    if kind == "missing":
        return  # (the build of a missing root is checked by the edges work: item 2)
    invoke(["data", "build", "--benchmark", "vh7", "--data", data], code=2, inputs=[data])


@pytest.mark.parametrize("bench", [["metrics", "--pairs", "2", "--cells", "1"], ["interpreter"]])
def test_bench_with_a_missing_data_root(tmp_path: Path, bench: list[str]) -> None:
    invoke(["bench", *bench, "--data", tmp_path / "no"], code=2, message="data root not found")


def test_doctor_with_a_missing_data_root(tmp_path: Path) -> None:
    res = invoke(["doctor", "--data", tmp_path / "no" / "such", "--json"], code=1)
    rows = {r["name"]: r for r in json.loads(res.stdout)}
    assert rows["data root"]["status"] == "missing"


@pytest.mark.parametrize("kind", ["missing", "directory", "empty", "non_utf8",
                                  "malformed_json"])
def test_train_init_and_precomputed_summaries(tmp_path: Path, kind: str) -> None:
    bad = make_input(tmp_path, "thing.jsonl", BAD_JSON[kind])
    out = tmp_path / "ckpt"
    invoke(["train", "apm", "--arch", "bart", "--init", bad, "--objective", "il", "--out", out],
           code=2, inputs=[bad], outputs=[out])
    if kind in ("empty", "directory"):
        return  # empty: no summary for any episode (the edges work: sum:missing_summary)
    run = tmp_path / "run"
    invoke(["run", "--sum", f"precomputed={bad}", "--apm", "retrieval", "--output", run,
            "--limit", "1", "--no-cache", "--no-progress"], code=2, inputs=[bad], outputs=[run])


BAD_TOML: dict[str, str | bytes | None] = {
    "missing": None,
    "directory": "DIR",
    "non_utf8": b'name = "caf\xe9"\n',
    "malformed": "name = \n[[[",
    "bom": "\ufefflimit = 1\n",
    "wrong_type": 'seeds = "zero"\n',
    "nan": "batch_size = nan\n",
    "inf": "limit = inf\n",
    "negative": "limit = -5\n",
    "fraction": "limit = 2.5\n",
    "unknown_key": "bogus = 1\n",
    "huge_seed": "seeds = [100000000000000000000000]\n",
    "nul": 'name = "a\x00b"\n',
}
@pytest.mark.parametrize("kind", sorted(BAD_TOML))
def test_run_config(tmp_path: Path, kind: str) -> None:
    config = make_input(tmp_path, "run.toml", BAD_TOML[kind])
    out = tmp_path / "run"
    invoke(["run", "--config", config, "--output", out, "--no-cache", "--no-progress",
            "--limit", "1", "--metrics", "Bleu_1"], code=2, inputs=[config], outputs=[out])


@pytest.mark.parametrize("kind", [k for k in sorted(BAD_TOML) if k != "huge_seed"])
def test_tables_grid(tmp_path: Path, kind: str) -> None:
    content = BAD_TOML[kind]
    if isinstance(content, str) and kind not in ("malformed", "directory", "bom"):
        content = '[grid]\nsum = ["oracle"]\napm = ["retrieval"]\n[run]\n' + content
    grid = make_input(tmp_path, "grid.toml", content)
    out = tmp_path / "reports"
    invoke(["tables", "--grid", grid, "--out", out], code=2, inputs=[grid], outputs=[out])

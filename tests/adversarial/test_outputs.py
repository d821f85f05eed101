"""Outputs: never onto an input, never into a missing or read-only folder, complete or absent."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vheval.fileio import MARKER

from .conftest import copy_run, invoke, read_only_folder

GRAPH = {"nodes": [{"id": 1, "class_name": "kitchen", "category": "Rooms"},
                   {"id": 2, "class_name": "character", "category": "Characters"}],
         "edges": [{"from_id": 2, "relation_type": "INSIDE", "to_id": 1}]}


@pytest.fixture
def run(tmp_path: Path) -> Path:
    return copy_run("oracle-retrieval", tmp_path)


@pytest.fixture
def graph(tmp_path: Path) -> Path:
    path = tmp_path / "graph.json"
    path.write_text(json.dumps(GRAPH), encoding="utf-8")
    return path


def test_report_out_is_the_run_dir(run: Path) -> None:
    invoke(["report", run, "--out", run], code=2, inputs=[run], message="also an input")


def test_report_out_is_an_input_file(run: Path) -> None:
    scores = run / "scores.json"
    invoke(["report", scores, "--out", scores], code=2, inputs=[run], message="also an input")


def test_report_out_is_a_file(run: Path, tmp_path: Path) -> None:
    target = tmp_path / "report.txt"
    target.write_text("mine")
    invoke(["report", run, "--out", target], code=2, inputs=[run, target], message="is a file")


def test_report_out_in_a_read_only_folder(run: Path, tmp_path: Path) -> None:
    out = read_only_folder(tmp_path) / "reports"
    invoke(["report", run, "--out", out], code=2, inputs=[run], outputs=[out],
           message="not writable")


def test_report_out_in_missing_folders_is_created(run: Path, tmp_path: Path) -> None:
    out = tmp_path / "a" / "b" / "reports"
    invoke(["report", run, "--out", out, "--format", "md,csv"], code=0, inputs=[run])
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "report.md", "tidy.csv"]
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("which", ["scores.json", "records.jsonl", "manifest.json"])
def test_compare_markdown_onto_an_input(run: Path, which: str) -> None:
    invoke(["compare", run, run, "--markdown", run / which], code=2, inputs=[run],
           message="also an input")


def test_compare_markdown_in_a_missing_or_read_only_folder(run: Path, tmp_path: Path) -> None:
    missing = tmp_path / "no" / "summary.md"
    invoke(["compare", run, run, "--markdown", missing], code=2, inputs=[run], outputs=[missing],
           message="does not exist")
    ro = read_only_folder(tmp_path) / "summary.md"
    invoke(["compare", run, run, "--markdown", ro], code=2, inputs=[run], outputs=[ro],
           message="not writable")
    folder = tmp_path / "folder"
    folder.mkdir()
    invoke(["compare", run, run, "--markdown", folder], code=2, inputs=[run, folder],
           message="is a directory")


def test_compare_markdown_appends_complete_sections(run: Path, tmp_path: Path) -> None:
    md = tmp_path / "summary.md"
    md.write_text("# earlier step\n", encoding="utf-8")
    invoke(["compare", run, run, "--markdown", md, "--metric", "exec_rate"], code=0,
           inputs=[run])
    first = md.read_text(encoding="utf-8")
    assert first.startswith("# earlier step\n") and r"exec\_rate" in first
    invoke(["compare", run, run, "--markdown", md, "--metric", "exec_rate"], code=0,
           inputs=[run])
    assert md.read_text(encoding="utf-8") == first + first[len("# earlier step\n"):]


def test_render_out_onto_the_graph(graph: Path) -> None:
    invoke(["render", "--graph", graph, "--out", graph], code=2, inputs=[graph],
           message="also an input")


def test_render_out_in_missing_read_only_or_directory(graph: Path, tmp_path: Path) -> None:
    missing = tmp_path / "no" / "obs.png"
    invoke(["render", "--graph", graph, "--out", missing], code=2, inputs=[graph],
           outputs=[missing], message="does not exist")
    ro = read_only_folder(tmp_path) / "obs.png"
    invoke(["render", "--graph", graph, "--out", ro], code=2, inputs=[graph], outputs=[ro],
           message="not writable")
    invoke(["render", "--graph", graph, "--out", tmp_path], code=2, inputs=[graph, tmp_path],
           message="is a directory")


def test_render_writes_a_complete_png(graph: Path, tmp_path: Path) -> None:
    out = tmp_path / "obs.png"
    invoke(["render", "--graph", graph, "--out", out], code=0, inputs=[graph])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_render_failure_leaves_an_existing_output_untouched(graph: Path, tmp_path: Path) -> None:
    out = tmp_path / "obs.png"
    out.write_bytes(b"previous image")
    invoke(["render", "--graph", graph, "--out", out, "--view", "bogus"], code=2,
           inputs=[graph], outputs=[out])


def test_tables_out_is_the_grid_file_or_read_only(tmp_path: Path) -> None:
    grid = tmp_path / "grid.toml"
    grid.write_text('[grid]\nsum = ["oracle"]\napm = ["retrieval"]\n', encoding="utf-8")
    invoke(["tables", "--grid", grid, "--out", grid], code=2, inputs=[grid])
    out = read_only_folder(tmp_path) / "reports"
    invoke(["tables", "--grid", grid, "--out", out], code=2, inputs=[grid], outputs=[out],
           message="not writable")


def test_run_output_is_a_file(tmp_path: Path) -> None:
    config = tmp_path / "run.toml"
    config.write_text("limit = 1\n", encoding="utf-8")
    invoke(["run", "--config", config, "--output", config, "--no-cache", "--no-progress"],
           code=2, inputs=[config])

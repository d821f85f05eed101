"""``vheval data info | fetch | build`` through Typer's CliRunner on the real app."""

from __future__ import annotations

import json
import socket
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app

from vheval.paths import demo_root

runner = CliRunner()


def _flat(text: str) -> str:
    """Output with rich's line wrapping undone."""
    return " ".join(text.split())


def _broken_root(tmp_path: Path, tiny_files: dict[str, bytes]) -> Path:
    root = tmp_path / "root"
    (root / "example_graphs").mkdir(parents=True)
    (root / "example_graphs" / "TrimmedTestScene1_graph.json").write_text('{"nodes": [')
    (root / "example_graphs" / "TrimmedTestScene2_graph.json").write_text(
        json.dumps({"nodes": [], "edges": []}))
    for name, data in tiny_files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(data)
    progs = sorted(n for n in tiny_files if n.endswith(".txt"))
    (root / progs[0]).write_bytes(b"T\nD\n\n[WALK] <k\xff> (1.1)\n")
    graphs = sorted(n for n in tiny_files if n.endswith(".json"))
    (root / graphs[1]).write_text('{"init_graph": {"nodes": []}}')
    return root


def test_info_json_on_the_demo() -> None:
    res = runner.invoke(app, ["data", "info", "--data", str(demo_root()), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["scenes"] == [1, 2, 3, 4, 5, 6, 7]
    assert doc["programs"] == 51 and doc["problems"] == []


def test_info_on_the_shared_data(shared_vh: Path) -> None:
    res = runner.invoke(app, ["data", "info", "--data", str(shared_vh), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["scenes"] == [1, 2, 3, 4, 5, 6, 7]
    assert doc["programs"] == 518 and doc["graph_files"] == 518
    assert doc["goal_specs"] == doc["goal_specs_matched"] == 338  # 342 less EAI's 4 empty goals and doc["goal_titles"] == 26
    assert doc["problems"] == []
    assert doc["scene_details"][0]["nodes"] == 275 and doc["scene_details"][0]["edges"] == 5672


def test_info_lists_problems_per_file(tmp_path: Path, tiny_files: dict[str, bytes]) -> None:
    root = _broken_root(tmp_path, tiny_files)
    res = runner.invoke(app, ["data", "info", "--data", str(root), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    reasons = {Path(p["path"].split("[")[0]).name: p["reason"] for p in doc["problems"]}
    assert "malformed JSON" in reasons["TrimmedTestScene1_graph.json"]
    assert "UTF-8" in reasons["file1_1.txt"]
    assert "'nodes' and 'edges'" in reasons["file2_1.json"]
    assert doc["scenes"] == [2] and doc["programs"] == 1
    text = runner.invoke(app, ["data", "info", "--data", str(root)])
    assert text.exit_code == 0 and "3 problem(s)" in _flat(text.stdout)


def test_info_missing_root_is_a_clean_error(tmp_path: Path) -> None:
    res = runner.invoke(app, ["data", "info", "--data", str(tmp_path / "nope")])
    assert res.exit_code == 2
    assert "data root not found" in _flat(res.output) and "Traceback" not in res.output


def test_fetch_offline_fails_fast(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def offline(*_a: object, **_k: object) -> socket.socket:
        raise OSError("Network is unreachable")

    monkeypatch.setattr(socket, "create_connection", offline)
    res = runner.invoke(app, ["data", "fetch", "--data", str(tmp_path / "r")])
    assert res.exit_code == 3
    assert "cannot reach" in _flat(res.output) and "internet" in _flat(res.output)


def test_build_rejects_unknown_benchmark(tmp_path: Path) -> None:
    res = runner.invoke(app, ["data", "build", "--benchmark", "demo", "--data", str(tmp_path)])
    assert res.exit_code == 2 and "cannot build benchmark 'demo'" in _flat(res.output)


def test_info_reports_a_truncated_archive(tmp_path: Path, tiny_files: dict[str, bytes],
                                          make_tar: Callable[..., Path]) -> None:
    padded = {**tiny_files, "zz/pad.json": b'{"x": "' + b"q" * 200_000 + b'"}'}
    path = make_tar(tmp_path / "programs_processed_precond_nograb_morepreconds.tar.xz", padded)
    path.write_bytes(path.read_bytes()[:-40])
    res = runner.invoke(app, ["data", "info", "--data", str(path), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert any(p["path"].startswith(str(path)) and "truncated or corrupt" in p["reason"]
               for p in doc["problems"])
    assert doc["programs"] == 2  # what was read before the damage is still counted


def test_unknown_benchmark_is_a_clean_error() -> None:
    from vheval.data import load_benchmark
    from vheval.errors import DataError

    with pytest.raises(DataError, match="unknown benchmark 'vh9'; expected one of demo, vh7"):
        load_benchmark("vh9")

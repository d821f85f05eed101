"""`vheval run` and `vheval bench pipeline` through the CLI (Typer's CliRunner)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app

#: every run scores text through pycocoevalcap's PTB tokenizer (Java)
pytestmark = pytest.mark.java


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))


def test_run_prints_the_table_and_the_run_directory(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", "--limit", "3", "--metrics", "Bleu,CIDEr",
                                      "--output", str(out), "--no-progress"])
    assert result.exit_code == 0, result.output
    assert "blip=bundled:sum-blip ->" in result.output and "all" in result.output
    assert f"run directory: {out}" in result.output.replace("\n", "")
    assert (out / "scores.json").is_file() and (out / "manifest.json").is_file()


def test_run_reads_a_toml_config_and_flags_win(tmp_path: Path) -> None:
    toml = tmp_path / "run.toml"
    toml.write_text('apm = "gold"\nlimit = 2\nmetrics = ["Bleu_1"]\nmode = "closed"\n')
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["run", "--config", str(toml), "--mode", "open",
                                      "--output", str(out), "--no-progress"])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["apm"] == "gold" and manifest["config"]["mode"] == "open"
    assert manifest["n_records"] == 2


def test_bench_pipeline_json_for_the_baselines() -> None:
    result = CliRunner().invoke(app, ["bench", "pipeline", "--json", "--limit", "2",
                                      "--no-tiny"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output[result.output.index("{"):])
    modes = [(r["sum"], r["apm"], r["mode"]) for r in report["results"]]
    assert modes == [("oracle", "retrieval", "open"), ("oracle", "retrieval", "closed")]
    for r in report["results"]:
        assert r["cold"]["episodes"] == r["cached"]["episodes"] == 2
        assert r["cached"]["cache_misses"] == 0 and r["cached"]["cache_hits"] > 0
        assert r["rerun"]["episodes"] == 0  # the finished run is resumed: nothing to do

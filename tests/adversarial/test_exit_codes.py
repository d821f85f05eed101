"""Exit codes that match the README (issue 22, items 14-15): input and configuration problems
are exit 2 with one paragraph naming the file, the machine's failures a clean exit 3, Ctrl-C
130 saying what was kept; nothing is left half-written."""

from __future__ import annotations

import errno
import json
import os
import shutil
from pathlib import Path

import pytest

from .conftest import REPO, invoke

GRAPH = {"nodes": [{"id": 1, "class_name": "kitchen", "category": "Rooms"},
                   {"id": 2, "class_name": "character", "category": "Characters"}],
         "edges": [{"from_id": 2, "relation_type": "INSIDE", "to_id": 1}]}


def _run_args(out: Path, *extra: object) -> list[object]:
    return ["run", "--sum", "oracle", "--apm", "retrieval", "--limit", "1", "--metrics", "Bleu",
            "--no-progress", "--output", out, *extra]


def _execute_input(tmp_path: Path) -> Path:
    graph = tmp_path / "g.json"
    graph.write_text(json.dumps(GRAPH), encoding="utf-8")
    inp = tmp_path / "in.jsonl"
    inp.write_text(json.dumps({"id": 1, "program_text": "[Walk] <kitchen> (1)",
                               "graph": str(graph)}) + "\n", encoding="utf-8")
    return inp


# ------------------------------------------------------------------ the cache folder

@pytest.mark.parametrize("where", ["a file", "under a file"])
def test_vheval_cache_that_cannot_be_a_folder(tmp_path: Path, where: str,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("mine")
    monkeypatch.setenv("VHEVAL_CACHE", str(blocker if where == "a file" else blocker / "sub"))
    invoke(_run_args(tmp_path / "run"), code=2, inputs=[blocker], message="$VHEVAL_CACHE")


# ------------------------------------------------------------------ train options

@pytest.mark.parametrize("args, message", [
    (["--threads", "-1"], "--threads"), (["--steps", "0"], "--steps"),
    (["--batch-size", "0"], "--batch-size"), (["--seeds", "\u0663"], "--seeds"),
    (["--seeds", "\uff11"], "--seeds")])
def test_train_options_out_of_range(tmp_path: Path, args: list[str], message: str) -> None:
    from typer.testing import CliRunner
    from vheval_cli.app import app

    out = tmp_path / "ckpt"
    res = CliRunner().invoke(app, ["train", "apm", "--arch", "bart", "--out", str(out), *args])
    assert res.exit_code == 2, res.output  # a usage error (Click's panel) or vheval's paragraph
    assert message in res.output and "Traceback" not in res.output and not out.exists()


# ------------------------------------------------------------------ doctor

def test_doctor_with_a_missing_vheval_data(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_DATA", str(tmp_path / "nonexistent"))
    res = invoke(["doctor", "--json"], code=1)
    data = next(c for c in json.loads(res.stdout) if c["name"] == "data root")
    assert data["status"] == "missing" and "$VHEVAL_DATA" in data["detail"]


# ------------------------------------------------------------------ TOML settings

def test_run_config_with_a_bom_names_it(tmp_path: Path) -> None:
    config = tmp_path / "run.toml"
    config.write_bytes(b'\xef\xbb\xbfbenchmark = "demo"\n')
    invoke(["run", "--config", config, "--output", tmp_path / "r"], code=2, inputs=[config],
           outputs=[tmp_path / "r"], message="byte-order mark")


def test_grid_with_a_bom_names_it(tmp_path: Path) -> None:
    grid = tmp_path / "grid.toml"
    grid.write_bytes(b'\xef\xbb\xbfname = "g"\n')
    invoke(["tables", "--grid", grid, "--out", tmp_path / "t"], code=2, inputs=[grid],
           outputs=[tmp_path / "t"], message="byte-order mark")


@pytest.mark.parametrize("value", ["7", "[]", '"maybe"', "1.5"])
def test_run_config_no_cache_of_a_wrong_type(tmp_path: Path, value: str) -> None:
    config = tmp_path / "run.toml"
    config.write_text(f"no_cache = {value}\n", encoding="utf-8")
    invoke(_run_args(tmp_path / "r", "--config", config), code=2, inputs=[config],
           outputs=[tmp_path / "r"], message="no_cache")


def test_run_config_no_cache_false_as_a_string_keeps_the_cache(tmp_path: Path) -> None:
    from vheval.pipeline.config import RunConfig

    config = tmp_path / "run.toml"
    config.write_text('no_cache = "false"\n', encoding="utf-8")
    assert RunConfig.from_toml(config).cache is True
    config.write_text("no_cache = true\n", encoding="utf-8")
    assert RunConfig.from_toml(config).cache is False


@pytest.mark.parametrize("seeds", ["\uff11", "\u0663", "0,\u0661", "\u00b2"])
def test_run_seeds_in_non_ascii_digits(tmp_path: Path, seeds: str) -> None:
    invoke(_run_args(tmp_path / "r", "--seeds", seeds), code=2, outputs=[tmp_path / "r"],
           message="seeds")


def test_run_envs_in_non_ascii_digits(tmp_path: Path) -> None:
    invoke(_run_args(tmp_path / "r", "--envs", "\u0663"), code=2, outputs=[tmp_path / "r"])


# ------------------------------------------------------------------ the machine's failures

def test_a_full_disk_is_a_clean_error_and_leaves_no_temp_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    out = tmp_path / "run"
    res = invoke(_run_args(out), code=3)
    assert res.stderr.startswith("error:") and "No space left on device" in res.stderr
    assert "vheval bug" not in res.stderr
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]


def test_execute_to_dev_full_is_a_clean_error(tmp_path: Path) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    res = invoke(["execute", "--input", _execute_input(tmp_path), "--output", "/dev/full"],
                 code=3)
    assert "No space left on device" in res.stderr and "vheval bug" not in res.stderr


def test_ctrl_c_says_what_was_kept(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import vheval_cli.execute_cmd as cmd

    def interrupted(*args: object, **kwargs: object) -> str:
        raise KeyboardInterrupt

    monkeypatch.setattr(cmd, "execute_files", interrupted)
    res = invoke(["execute", "--input", _execute_input(tmp_path), "--output",
                  tmp_path / "out.jsonl"], code=130, outputs=[tmp_path / "out.jsonl"])
    assert "finished episode are kept" in " ".join(res.stderr.split())
    assert "rerun the same command" in res.stderr


# ------------------------------------------------------------------ checkpoints

@pytest.mark.slow
@pytest.mark.models
@pytest.mark.parametrize("content", [b"", b"\x08\x00\x00\x00\x00\x00\x00\x00{", b"\x80\x04K\x01."])
def test_bad_safetensors_weights_are_an_input_error_naming_the_file(
        tmp_path: Path, content: bytes) -> None:
    pytest.importorskip("torch")
    ckpt = tmp_path / "ckpt"
    shutil.copytree(REPO / "checkpoints" / "apm-bart-il", ckpt)
    (ckpt / "model.safetensors").write_bytes(content)
    invoke(["run", "--sum", "oracle", "--apm", f"bart={ckpt}", "--limit", "1", "--metrics",
            "Bleu", "--no-progress", "--no-cache", "--output", tmp_path / "r"], code=2,
           inputs=[ckpt], message="model.safetensors")

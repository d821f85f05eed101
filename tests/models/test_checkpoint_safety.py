"""Checkpoints never run code unless told to: pickles, auto_map, missing folders (issue 10)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

from vheval.errors import AdapterError
from vheval.models import build_predictor
from vheval.models.checkpoint import resolve_checkpoint


class _Evil:
    """A pickle payload that writes a file when unpickled."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, ...]:
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture(scope="module")
def tiny_t5(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("torch")
    pytest.importorskip("transformers")
    from vheval.models.tiny import build_tiny

    return build_tiny("t5", tmp_path_factory.mktemp("tiny") / "t5")


def _copy_without_weights(src: Path, dst: Path) -> Path:
    dst.mkdir(parents=True, exist_ok=True)
    for p in src.iterdir():
        if p.is_file() and not p.name.endswith(".safetensors"):
            (dst / p.name).write_bytes(p.read_bytes())
    return dst


@pytest.mark.models
def test_a_malicious_pickle_runs_nothing(tiny_t5: Path, tmp_path: Path) -> None:
    import torch

    folder = _copy_without_weights(tiny_t5, tmp_path / "evil")
    marker = tmp_path / "PWNED"
    torch.save({"weight": _Evil(marker)}, folder / "pytorch_model.bin")
    with pytest.raises(AdapterError, match="allow-pickle"):  # refused before any load
        build_predictor(f"t5={folder}")
    assert not marker.exists()
    with pytest.raises(AdapterError, match="refused to load") as exc:
        build_predictor(f"t5={folder}", allow_pickle=True)  # loaded with weights_only=True
    assert "none of them was run" in exc.value.message and "safetensors" in (exc.value.hint or "")
    assert not marker.exists()


@pytest.mark.models
def test_a_malicious_pickle_through_the_cli_is_exit_2_without_traceback(
        tiny_t5: Path, tmp_path: Path) -> None:
    import torch
    from typer.testing import CliRunner
    from vheval_cli.app import app

    folder = _copy_without_weights(tiny_t5, tmp_path / "evil")
    marker = tmp_path / "PWNED"
    torch.save({"weight": _Evil(marker)}, folder / "pytorch_model.bin")
    result = CliRunner().invoke(app, ["run", "--sum", "oracle", "--apm", f"t5={folder}",
                                      "--allow-pickle", "--output", str(tmp_path / "run"),
                                      "--no-progress"])
    assert result.exit_code == 2, result.output
    assert "refused to load" in result.output and "Traceback" not in result.output
    assert not marker.exists() and not (tmp_path / "run").exists()


@pytest.mark.parametrize("where", ["config.json", "tokenizer_config.json"])
def test_auto_map_needs_trust_remote_code(where: str, tmp_path: Path) -> None:
    folder = tmp_path / "ckpt"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"model_type": "t5"}))
    (folder / "model.safetensors").write_bytes(b"")
    doc = json.loads((folder / where).read_text()) if (folder / where).exists() else {}
    doc["auto_map"] = {"AutoModelForSeq2SeqLM": "modeling_evil.EvilModel"}
    (folder / where).write_text(json.dumps(doc))
    with pytest.raises(AdapterError, match="declares its own code") as exc:
        resolve_checkpoint("t5", str(folder), role="apm")
    assert where in exc.value.message and "EvilModel" not in exc.value.message
    assert "AutoModelForSeq2SeqLM" in exc.value.message
    assert "--trust-remote-code" in (exc.value.hint or "")
    assert resolve_checkpoint("t5", str(folder), role="apm", trust_remote_code=True).path == \
        folder.resolve()


@pytest.mark.parametrize("spec", ["./ckpt/none", "ckpt/deeper/none"])
def test_a_missing_local_folder_says_so(spec: str, tmp_path: Path,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(AdapterError, match="does not exist") as exc:
        resolve_checkpoint("bart", spec, role="apm")
    assert "hf download" not in (exc.value.hint or "")
    assert "vheval train apm --out" in (exc.value.hint or "")

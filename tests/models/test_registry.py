"""Registry, spec parsing, decoding validation and the offline checkpoint checks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from vheval.errors import AdapterError, ConfigError
from vheval.models import (
    PREDICTORS,
    SUMMARIZERS,
    Decoding,
    build_predictor,
    build_summarizer,
    checkpoint_digest,
    parse_spec,
    resolve_checkpoint,
)


def test_builtin_names() -> None:
    assert set(SUMMARIZERS.names()) >= {"blip", "git", "vision-encoder-decoder", "hf", "oracle",
                                        "precomputed"}
    assert set(PREDICTORS.names()) >= {"bart", "t5", "bert", "roberta", "hf", "retrieval", "gold"}


def test_cli_import_and_listing_never_import_torch() -> None:
    code = (
        "import sys, vheval_cli.app, vheval.models as m; m.SUMMARIZERS.names(); "
        "m.build_summarizer('oracle'); m.build_predictor('retrieval'); "
        "print(sorted(k for k in ('torch', 'transformers', 'tokenizers') if k in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize(
    ("spec", "parsed"),
    [("bart", ("bart", None)), ("BLIP=/a/b", ("blip", "/a/b")), (" hf = org/name ", ("hf", "org/name")),
     ("x=a=b", ("x", "a=b"))],
)
def test_parse_spec(spec: str, parsed: tuple[str, str | None]) -> None:
    assert parse_spec(spec) == parsed


@pytest.mark.parametrize("spec", ["", "=x", "bart="])
def test_parse_spec_rejects(spec: str) -> None:
    with pytest.raises(ConfigError):
        parse_spec(spec)


def test_unknown_adapter_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="unknown action predictor 'gpt9'") as info:
        build_predictor("gpt9")
    assert "retrieval" in (info.value.hint or "")


@pytest.mark.parametrize(
    "kwargs",
    [{"strategy": "beam", "num_beams": 1}, {"num_beams": 3}, {"strategy": "sample"},
     {"strategy": "sample", "seed": 0, "temperature": 0.0}, {"max_new_tokens": 0},
     {"strategy": "nucleus"}],
)
def test_decoding_rejects_inconsistent_settings(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        Decoding(**kwargs)


def test_decoding_beam_helper() -> None:
    assert Decoding.beam(1) == Decoding()
    assert Decoding.beam(4).to_dict() == {"strategy": "beam", "num_beams": 4, "max_new_tokens": 64,
                                          "seed": None, "temperature": 1.0}


# --- checkpoints ------------------------------------------------------------------------------


def test_default_checkpoint_missing_from_cache_names_both_fixes(tmp_path: Path) -> None:
    with pytest.raises(AdapterError) as info:
        resolve_checkpoint("bart", None, role="apm", cache_dir=tmp_path)
    text = str(info.value)
    assert "'facebook/bart-base'" in text
    assert "hf download facebook/bart-base" in text and "--apm bart=PATH" in text


def test_missing_folder_and_folder_without_weights(tmp_path: Path) -> None:
    with pytest.raises(AdapterError, match="does not exist"):
        build_predictor(f"bart={tmp_path / 'nope'}")
    (tmp_path / "config.json").write_text("{}")
    with pytest.raises(AdapterError, match="holds no weights") as info:
        build_summarizer(f"blip={tmp_path}")
    assert "--sum blip=PATH" in str(info.value)


def test_hf_adapter_needs_a_checkpoint() -> None:
    with pytest.raises(AdapterError, match="no default checkpoint"):
        build_predictor("hf")


def test_pickle_weights_refused_unless_allowed(tmp_path: Path) -> None:
    (tmp_path / "config.json").write_text("{}")
    (tmp_path / "pytorch_model.bin").write_bytes(b"not really")
    with pytest.raises(AdapterError, match="allow-pickle"):
        resolve_checkpoint("bart", str(tmp_path), role="apm")
    ck = resolve_checkpoint("bart", str(tmp_path), role="apm", allow_pickle=True)
    assert not ck.safetensors and ck.path == tmp_path.resolve()


def test_digest_depends_on_content_not_path(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        d.mkdir()
        (d / "config.json").write_text(json.dumps({"d_model": 64}))
        (d / "model.safetensors").write_bytes(b"\x00" * 32)
    assert checkpoint_digest(a) == checkpoint_digest(b)
    (b / "model.safetensors").write_bytes(b"\x01" * 32)
    assert checkpoint_digest(a) != checkpoint_digest(b)
    assert resolve_checkpoint("bart", str(a), role="apm").digest == checkpoint_digest(a)


def test_entry_point_plugins_build_like_builtins(monkeypatch: pytest.MonkeyPatch) -> None:
    from importlib.metadata import EntryPoint

    import vheval.models.registry as reg
    from vheval.registry import Registry

    plugin = EntryPoint("my-oracle", "vheval.models.oracle:build", "vheval.sum")
    monkeypatch.setattr("vheval.registry.entry_points",
                        lambda group: [plugin] if group == "vheval.sum" else [])
    fresh: Registry[reg.SummarizerFactory] = Registry("summarizer", "vheval.sum")
    monkeypatch.setattr(reg, "SUMMARIZERS", fresh)
    assert "my-oracle" in fresh.names()
    assert build_summarizer("my-oracle=3").describe()["args"] == {"max_items": 3}

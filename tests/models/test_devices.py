"""``--device auto|cpu|cuda`` and ``--dtype``: the choice logic (cuda monkeypatched, no GPU
needed), the refusals, what the manifest and cache keys record; length buckets keep order."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vheval.errors import ConfigError
from vheval.models import devices

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def gpu(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(devices, "cuda_available", lambda: True)


@pytest.fixture
def no_gpu(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(devices, "cuda_available", lambda: False)


@pytest.mark.usefixtures("gpu")
def test_auto_picks_cuda_when_torch_sees_one() -> None:
    from vheval.pipeline import RunConfig

    assert devices.resolve_device("auto") == "cuda"
    cfg = RunConfig(device="auto", sum="oracle", apm="retrieval")
    assert cfg.device == "cuda" and cfg.identity()["device"] == "cuda"
    assert cfg.to_json()["device"] == "cuda"  # what the manifest's config block holds
    half = RunConfig(device="auto", dtype="bfloat16", sum="oracle", apm="retrieval")
    assert half.identity()["dtype"] == "bfloat16"
    assert half.config_hash() != cfg.config_hash()


@pytest.mark.usefixtures("no_gpu")
def test_auto_is_cpu_without_one_and_hashes_as_cpu() -> None:
    from vheval.pipeline import RunConfig

    auto = RunConfig(device="auto", sum="oracle", apm="retrieval")
    cpu = RunConfig(device="cpu", sum="oracle", apm="retrieval")
    assert auto.device == "cpu"
    assert auto.config_hash() == cpu.config_hash()  # same run directory, so it resumes
    assert "dtype" not in cpu.identity()  # float32: the hashes of earlier runs are unchanged
    with pytest.raises(ConfigError, match="no CUDA device"):
        devices.resolve_device("cuda")
    with pytest.raises(ConfigError, match="is for GPUs"):
        RunConfig(device="auto", dtype="float16")
    bf16 = RunConfig(device="auto", dtype="bfloat16", sum="oracle", apm="retrieval")
    assert bf16.identity()["dtype"] == "bfloat16"  # allowed on CPU (measured faster here)
    with pytest.raises(ConfigError, match="dtype must be one of"):
        RunConfig(dtype="int8")
    with pytest.raises(ConfigError, match="device must be one of"):
        RunConfig(device="tpu")


@pytest.mark.usefixtures("gpu")
def test_half_precision_with_the_latent_coupling_is_refused() -> None:
    from vheval.pipeline import RunConfig

    with pytest.raises(ConfigError, match="latent"):
        RunConfig(device="cuda", dtype="float16", coupling="latent")


def test_cli_refuses_float16_on_cpu_with_exit_2(tmp_path: Path) -> None:
    from typer.testing import CliRunner
    from vheval_cli.app import app

    result = CliRunner().invoke(app, ["run", "--sum", "oracle", "--apm", "retrieval",
                                      "--device", "cpu", "--dtype", "float16", "--limit", "1",
                                      "--output", str(tmp_path / "r"), "--no-progress"])
    assert result.exit_code == 2, result.output
    assert "is for GPUs" in result.output and "float32" in result.output
    assert not (tmp_path / "r").exists()


@pytest.mark.models
def test_set_dtype_casts_and_enters_the_cache_key() -> None:
    import torch

    from vheval.models import build_predictor
    from vheval.models.types import ActionRequest

    apm = build_predictor(f"bart={ROOT / 'checkpoints' / 'apm-bart-reinforce'}")
    before = apm.describe()
    assert "dtype" not in before and "device" not in before  # CPU float32 keys unchanged
    apm.set_dtype("bfloat16")
    assert next(apm.model.parameters()).dtype == torch.bfloat16
    after = apm.describe()
    assert after["dtype"] == "bfloat16"
    assert json.dumps(after, sort_keys=True, default=str) != json.dumps(before, sort_keys=True,
                                                                         default=str)
    req = ActionRequest("e", "env1", "Watch TV", "I watch tv.", "I am in the living room.")
    assert isinstance(apm.predict([req])[0], str)


@pytest.mark.models
def test_length_buckets_return_outputs_in_input_order() -> None:
    from vheval.models import build_predictor
    from vheval.models.hf_apm import length_order
    from vheval.models.types import ActionRequest

    assert length_order([5, 6, 7, 8], [[1, 2, 3], [1], [1, 2], [1]]) == [6, 8, 7, 5]
    apm = build_predictor(f"bart={ROOT / 'checkpoints' / 'apm-bart-reinforce'}")
    descriptions = ["I watch tv.", "I go to the kitchen and open the fridge and take milk.",
                    "Read.", "I sit on the sofa in the living room and turn on the lamp.",
                    "I wash the dishes.", "I watch tv."]  # a duplicate: generated once
    reqs = [ActionRequest(f"e{i}", "env1", "Task", d, "I am in the living room.")
            for i, d in enumerate(descriptions)]
    alone = [apm.predict([r])[0] for r in reqs]
    apm.bucket = 2  # 5 distinct inputs: sorted by length into buckets of 2
    assert apm.predict(reqs) == alone

"""The shared loop: exact resume, NaN stop, refusal of a foreign checkpoint, seeding."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from vheval.errors import ConfigError
from vheval.models.train.data import ApmExample
from vheval.models.train.imitation import ImitationConfig, imitation_step_fn
from vheval.models.train.loop import (
    CHECKPOINT_DIR,
    LoopConfig,
    StepOutput,
    TrainingDiverged,
    batch_indices,
    run_loop,
)

pytestmark = pytest.mark.models


def _weights(model: Any) -> dict[str, Any]:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def test_batches_cover_each_epoch_once() -> None:
    seen = [i for step in range(3) for i in batch_indices(10, 4, step, seed=1)]
    assert sorted(seen) == list(range(10))
    assert batch_indices(10, 4, 0, seed=1) == batch_indices(10, 4, 0, seed=1)
    assert batch_indices(10, 4, 0, seed=1) != batch_indices(10, 4, 0, seed=2)


def test_resume_after_interruption_equals_uninterrupted_run(
    tmp_path: Path, tokenizer: Any, examples: list[ApmExample], model_factory: Any
) -> None:
    import torch

    cfg = ImitationConfig(batch_size=2)
    loop = LoopConfig(steps=8, lr=2e-3, checkpoint_every=2, log_every=1)

    ref = model_factory(dropout=0.1)  # dropout: resume must restore the per-step seeding
    run_loop(ref, imitation_step_fn(ref, tokenizer, examples, cfg, seed=0), loop, progress=False)

    first = model_factory(dropout=0.1)
    inner = imitation_step_fn(first, tokenizer, examples, cfg, seed=0)

    def crashing(step: int) -> StepOutput:
        if step == 5:
            raise KeyboardInterrupt
        return inner(step)

    with pytest.raises(KeyboardInterrupt):
        run_loop(first, crashing, loop, out=tmp_path, progress=False)
    assert (tmp_path / CHECKPOINT_DIR / "model.safetensors").is_file()

    second = model_factory(dropout=0.1, seed=123)  # fresh weights: must come from the checkpoint
    result = run_loop(second, imitation_step_fn(second, tokenizer, examples, cfg, seed=0), loop,
                      out=tmp_path, progress=False)
    assert result.resumed_from == 4
    assert [p["step"] for p in result.curve] == [float(s) for s in range(1, 9)]
    for name, value in _weights(ref).items():
        assert torch.allclose(value, second.state_dict()[name], atol=1e-6), name


def test_other_configuration_is_refused(tmp_path: Path, tokenizer: Any,
                                        examples: list[ApmExample], model_factory: Any) -> None:
    model = model_factory()
    step = imitation_step_fn(model, tokenizer, examples, ImitationConfig(batch_size=2), seed=0)
    run_loop(model, step, LoopConfig(steps=2), out=tmp_path, progress=False)
    with pytest.raises(ConfigError, match="different training configuration"):
        run_loop(model, step, LoopConfig(steps=2, lr=5e-4), out=tmp_path, progress=False)


def test_nan_loss_stops_with_clear_error(tmp_path: Path, model_factory: Any) -> None:
    import torch

    model = model_factory()
    weight = next(model.parameters())

    def step(i: int) -> StepOutput:
        scale = float("nan") if i == 2 else 1.0
        return StepOutput(weight.sum() * scale)

    with pytest.raises(TrainingDiverged, match="loss is nan at step 3"):
        run_loop(model, step, LoopConfig(steps=5, checkpoint_every=1), out=tmp_path,
                 progress=False)
    assert torch.isfinite(weight).all()  # the NaN step never reached the optimiser

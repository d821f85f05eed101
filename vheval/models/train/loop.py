"""The optimisation loop every objective shares: AdamW, seeds, checkpoints, resume, NaN stop.

An objective supplies ``step_fn(step) -> StepOutput`` (the loss of batch ``step``, plus extra
numbers to log such as REINFORCE's mean reward); this module owns everything else. Each step
re-seeds torch from ``(seed, step)`` and batches are a pure function of ``(seed, step)``, so a
run resumed from its last checkpoint ends with exactly the weights of an uninterrupted run.
"""

from __future__ import annotations

import json
import math
import os
import random
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Self, TypeVar

from vheval.errors import ConfigError, VhevalError

if TYPE_CHECKING:
    import torch

__all__ = [
    "CHECKPOINT_DIR",
    "MAX_TRIALS",
    "LoopConfig",
    "LoopResult",
    "StepOutput",
    "TrainingDiverged",
    "Trial",
    "batch_indices",
    "parse_seeds",
    "run_loop",
    "seed_everything",
    "trial_plan",
]

#: the folder (inside ``out``) holding the last resumable checkpoint
CHECKPOINT_DIR = "checkpoint-last"
_STATE = "trainer_state.pt"
_META = "trainer_state.json"

T = TypeVar("T")


#: the most trials one ``vheval train --seeds`` call trains (each is a full training run)
MAX_TRIALS = 32


@dataclass(frozen=True, slots=True)
class Trial:
    """One training run of a ``--seeds`` call: its seed, output folder and initialisation."""

    seed: int
    out: Path
    init: str


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0,1,2"`` -> ``(0, 1, 2)``; each seed in [0, 2**32), at most :data:`MAX_TRIALS`.

    Raises:
        ConfigError: not a comma list of distinct integers in range.

    Example:
        >>> parse_seeds("0, 1,2")
        (0, 1, 2)
    """
    items = [t.strip() for t in text.split(",") if t.strip()]
    try:
        if not all(t.isascii() for t in items):  # int() also reads "１" and "٣"
            raise ValueError(text)
        seeds = tuple(int(t) for t in items)
    except ValueError:
        raise ConfigError(f"--seeds must be a comma list of integers, got {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds must list distinct seeds, got {text!r}")
    if any(not 0 <= s < 2**32 for s in seeds) or len(seeds) > MAX_TRIALS:
        raise ConfigError(f"--seeds: each seed must be in [0, 2^32) and at most {MAX_TRIALS} "
                          f"of them, got {text!r}")
    return seeds


def trial_plan(out: Path, seeds: tuple[int, ...], init: str) -> list[Trial]:
    """The trials ``out/seed-N``; an ``init`` folder of trials (``init/seed-N`` exist, as for
    REINFORCE from imitation trials) gives trial N the init ``init/seed-N``.

    Raises:
        ConfigError: ``init`` holds trials but not one for a requested seed.
    """
    root = Path(init)
    has_trials = init != "tiny" and root.is_dir() and any(root.glob("seed-*"))
    plan = []
    for seed in seeds:
        start = init
        if has_trials:
            if not (root / f"seed-{seed}").is_dir():
                raise ConfigError(f"--init {init} holds trials but no seed-{seed}",
                                  hint="train that trial first, or pass --seeds with the "
                                       "seeds it has")
            start = str(root / f"seed-{seed}")
        plan.append(Trial(seed, out / f"seed-{seed}", start))
    return plan


class TrainingDiverged(VhevalError):
    """The loss became NaN or infinite; training stops instead of saving broken weights."""


@dataclass(frozen=True, slots=True)
class LoopConfig:
    """Optimiser and bookkeeping settings (every field is recorded in the card)."""

    steps: int = 300
    """Optimiser steps in total."""
    lr: float = 1e-3
    """Peak AdamW learning rate."""
    weight_decay: float = 0.01
    """AdamW decoupled weight decay."""
    warmup_steps: int = 0
    """Linear warm-up steps, then linear decay to 10% of ``lr``."""
    grad_clip: float = 1.0
    """Max global gradient norm (0 disables clipping)."""
    seed: int = 0
    """Seeds data order, dropout and sampling."""
    log_every: int = 10
    """Record a curve point every this many steps."""
    eval_every: int = 0
    """Run validation every this many steps (0: only at the end)."""
    checkpoint_every: int = 50
    """Write the resumable checkpoint every this many steps (0: only at the end)."""
    threads: int | None = 1
    """``torch.set_num_threads``; 1 measured 5-10x faster than 2 on a loaded 2-core CPU."""

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ConfigError(f"steps must be >= 1, got {self.steps}")
        if not self.lr > 0:
            raise ConfigError(f"lr must be > 0, got {self.lr}")


@dataclass(frozen=True, slots=True)
class StepOutput:
    """One step's loss and the numbers to log next to it."""

    loss: torch.Tensor
    """Scalar loss to minimise (graph attached)."""
    logs: Mapping[str, float] = field(default_factory=dict)
    """Extra per-step numbers (``reward_mean``, ``reward_std``, ``baseline``...)."""


@dataclass(frozen=True, slots=True)
class LoopResult:
    """What a finished loop reports."""

    steps: int
    """Steps completed (== ``config.steps``)."""
    resumed_from: int
    """Step the run resumed from (0 for a fresh run)."""
    curve: list[dict[str, float]]
    """Training curve: ``{"step", "loss", "lr", ...logs}`` every ``log_every`` steps."""
    validation: list[dict[str, float]]
    """Validation results: ``{"step", ...metrics}``."""
    elapsed_s: float
    """Wall time of this invocation."""

    @property
    def final_validation(self) -> dict[str, float]:
        """The last validation's metrics (without its step), empty when none ran."""
        return {k: v for k, v in (self.validation[-1] if self.validation else {}).items()
                if k != "step"}


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy and torch."""
    import numpy as np
    import torch

    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def batch_indices(n: int, batch_size: int, step: int, seed: int) -> list[int]:
    """Indices of batch ``step``: epochs are seeded permutations of ``range(n)``.

    A pure function of its arguments, which is what makes resume exact.
    """
    if n < 1:
        raise ConfigError("no training examples")
    per_epoch = max(1, math.ceil(n / batch_size))
    epoch, pos = divmod(step, per_epoch)
    order = list(range(n))
    random.Random(seed * 1_000_003 + epoch).shuffle(order)
    return order[pos * batch_size : (pos + 1) * batch_size]


def _lr_lambda(config: LoopConfig) -> Callable[[int], float]:
    def f(step: int) -> float:
        if step < config.warmup_steps:
            return (step + 1) / max(1, config.warmup_steps)
        rest = max(1, config.steps - config.warmup_steps)
        return 1.0 - 0.9 * min(1.0, (step - config.warmup_steps) / rest)

    return f


def _save_checkpoint(out: Path, model: Any, optimizer: Any, scheduler: Any, step: int,
                     curve: list[dict[str, float]], validation: list[dict[str, float]],
                     fingerprint: str) -> None:
    import torch

    tmp = out / (CHECKPOINT_DIR + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    model.save_pretrained(tmp, safe_serialization=True)
    torch.save({"optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict()},
               tmp / _STATE)
    (tmp / _META).write_text(json.dumps({"step": step, "curve": curve, "validation": validation,
                                         "fingerprint": fingerprint}))
    final = out / CHECKPOINT_DIR
    old = out / (CHECKPOINT_DIR + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)


def _load_checkpoint(out: Path, model: Any, optimizer: Any, scheduler: Any,
                     fingerprint: str) -> tuple[int, list[dict[str, float]], list[dict[str, float]]]:
    import torch
    from safetensors.torch import load_file

    folder = out / CHECKPOINT_DIR
    if not (folder / _META).is_file():
        folder = out / (CHECKPOINT_DIR + ".old")
        if not (folder / _META).is_file():
            return 0, [], []
    meta = json.loads((folder / _META).read_text())
    if meta.get("fingerprint") != fingerprint:
        raise ConfigError(
            f"{out} holds a checkpoint of a different training configuration",
            hint="use another --out folder, or delete it to start over",
        )
    weights = sorted(folder.glob("*.safetensors"))
    state: dict[str, Any] = {}
    for w in weights:
        state.update(load_file(str(w)))
    _missing, unexpected = model.load_state_dict(state, strict=False)
    if unexpected:
        raise ConfigError(f"checkpoint {folder} does not match the model: unexpected {unexpected[:3]}")
    trainer = torch.load(folder / _STATE, weights_only=True)
    optimizer.load_state_dict(trainer["optimizer"])
    scheduler.load_state_dict(trainer["scheduler"])
    return int(meta["step"]), list(meta["curve"]), list(meta["validation"])


def fingerprint_of(payload: Mapping[str, Any]) -> str:
    """Stable digest of a JSON-able configuration (resume refuses a different one)."""
    import hashlib

    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def run_loop(
    model: Any,
    step_fn: Callable[[int], StepOutput],
    config: LoopConfig,
    *,
    out: Path | None = None,
    fingerprint: Mapping[str, Any] | None = None,
    evaluate: Callable[[], Mapping[str, float]] | None = None,
    progress: bool = True,
    description: str = "training",
    parameters: Sequence[Any] | None = None,
) -> LoopResult:
    """Optimise ``model`` for ``config.steps`` steps of ``step_fn``.

    Args:
        model: a ``transformers`` model (``save_pretrained``) in train mode on return of
            each step.
        step_fn: loss of step ``step`` (0-based); must be a pure function of the step and
            the current weights (batches from :func:`batch_indices`).
        config: optimiser settings.
        out: folder for the resumable checkpoint; resumes from it when present.
        fingerprint: the training configuration; a checkpoint with another is refused.
        evaluate: validation callback, run every ``eval_every`` steps and at the end.
        progress: show a rich progress bar with loss (and reward when logged).
        description: progress bar label.
        parameters: what to optimise (default: every parameter of ``model``).

    Raises:
        TrainingDiverged: the loss (or a gradient norm) is NaN/inf.
        ConfigError: ``out`` holds a checkpoint of another configuration.
    """
    import torch

    if config.threads:
        torch.set_num_threads(config.threads)
    params = list(parameters) if parameters is not None else list(model.parameters())
    optimizer = torch.optim.AdamW(params, lr=config.lr, weight_decay=config.weight_decay)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, _lr_lambda(config))
    fp = fingerprint_of({"loop": asdict(config), **(fingerprint or {})})
    start = 0
    curve: list[dict[str, float]] = []
    validation: list[dict[str, float]] = []
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        start, curve, validation = _load_checkpoint(out, model, optimizer, scheduler, fp)
    t0 = time.perf_counter()

    def validate(step: int) -> None:
        if evaluate is None:
            return
        model.eval()
        with torch.no_grad():
            metrics = dict(evaluate())
        model.train()
        validation.append({"step": float(step), **{k: float(v) for k, v in metrics.items()}})

    bar = _Progress(description, config.steps, start, enabled=progress)
    with bar:
        model.train()
        window: list[float] = []
        for step in range(start, config.steps):
            torch.manual_seed(config.seed * 1_000_003 + step)
            output = step_fn(step)
            loss = output.loss
            value = float(loss.detach())
            if not math.isfinite(value):
                raise TrainingDiverged(
                    f"{description}: loss is {value} at step {step + 1}; stopping without saving",
                    hint="lower --lr, enable gradient clipping, or check the data "
                    "(empty targets, rewards that are NaN)",
                )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()  # type: ignore[no-untyped-call]
            norm = torch.nn.utils.clip_grad_norm_(
                params, config.grad_clip if config.grad_clip > 0 else float("inf")
            )
            if not math.isfinite(float(norm)):
                raise TrainingDiverged(
                    f"{description}: gradient norm is {float(norm)} at step {step + 1}; stopping",
                    hint="lower --lr or enable gradient clipping (--grad-clip)",
                )
            optimizer.step()
            scheduler.step()
            window.append(value)
            done = step + 1
            logs = {k: float(v) for k, v in output.logs.items()}
            if done % config.log_every == 0 or done == config.steps:
                curve.append({"step": float(done), "loss": sum(window) / len(window),
                              "lr": float(scheduler.get_last_lr()[0]), **logs})
                window = []
            if config.eval_every and done % config.eval_every == 0 and done != config.steps:
                validate(done)
            if out is not None and config.checkpoint_every and done % config.checkpoint_every == 0:
                _save_checkpoint(out, model, optimizer, scheduler, done, curve, validation, fp)
            bar.update(done, value, logs)
        if not validation or validation[-1]["step"] != config.steps:
            validate(config.steps)
        if out is not None:
            _save_checkpoint(out, model, optimizer, scheduler, config.steps, curve, validation, fp)
    model.eval()
    return LoopResult(config.steps, start, curve, validation, time.perf_counter() - t0)


class _Progress:
    """A rich progress bar showing the step, loss and (when logged) reward."""

    def __init__(self, description: str, total: int, start: int, *, enabled: bool) -> None:
        self.enabled = enabled
        self.description = description
        self.total = total
        self.start = start
        self._progress: Any = None
        self._task: Any = None

    def __enter__(self) -> Self:
        if self.enabled:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            from vheval.terminal import make_console

            self._progress = Progress(
                TextColumn("{task.description}", style="bold", markup=False), BarColumn(),
                TextColumn("{task.completed}/{task.total}"), TextColumn("{task.fields[info]}"),
                TimeRemainingColumn(), transient=False, console=make_console(),
            )
            self._progress.__enter__()
            self._task = self._progress.add_task(self.description, total=self.total,
                                                 completed=self.start, info="")
        return self

    def update(self, done: int, loss: float, logs: Mapping[str, float]) -> None:
        if self._progress is None:
            return
        info = f"loss {loss:.4f}"
        if "reward_mean" in logs:
            info += f" reward {logs['reward_mean']:.3f}±{logs.get('reward_std', 0.0):.3f}"
            info += f" b {logs.get('baseline', 0.0):.3f}"
        self._progress.update(self._task, completed=done, info=info)

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.__exit__(None, None, None)

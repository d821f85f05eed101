"""REINFORCE: the loss and its gradient on hand-built numbers, baselines, and a learning run."""

from __future__ import annotations

from typing import Any

import pytest

from vheval.errors import ConfigError
from vheval.models.train.data import ApmExample
from vheval.models.train.grammar import ProgramGrammar, arities_from_programs
from vheval.models.train.imitation import predict_programs
from vheval.models.train.loop import LoopConfig, run_loop
from vheval.models.train.reinforce import ReinforceConfig, reinforce_loss, reinforce_step_fn

pytestmark = pytest.mark.models


def test_loss_and_gradient_on_a_hand_built_example() -> None:
    import torch

    # one input, k = 2: the rewarded sample (r=1) must gain probability, the other lose it
    logp = torch.tensor([[-1.0, -2.0]], requires_grad=True)
    loss = reinforce_loss(logp, torch.tensor([[1.0, 0.0]]), torch.tensor([0.5]))
    # -(1/2) * [(1 - .5)(-1) + (0 - .5)(-2)] = -(1/2) * (-.5 + 1) = -.25
    assert float(loss.detach()) == pytest.approx(-0.25)
    loss.backward()
    assert logp.grad is not None
    assert logp.grad.tolist() == [[-0.25, 0.25]]  # descent raises logp of the rewarded sample


def test_loss_averages_over_inputs_and_ignores_reward_gradients() -> None:
    import torch

    logp = torch.tensor([[-1.0, -3.0], [-2.0, -2.0]], requires_grad=True)
    rewards = torch.tensor([[1.0, 1.0], [0.0, 1.0]], requires_grad=True)
    baseline = torch.tensor([[0.0], [1.0]])
    loss = reinforce_loss(logp, rewards, baseline)
    # input 1: -(1/2)(1*-1 + 1*-3) = 2 ; input 2: -(1/2)(-1*-2 + 0) = -1 ; mean = 0.5
    assert float(loss.detach()) == pytest.approx(0.5)
    loss.backward()
    assert rewards.grad is None or float(rewards.grad.abs().sum()) == 0.0


def test_mean_baseline_gives_zero_loss_for_equal_rewards() -> None:
    import torch

    logp = torch.tensor([[-1.0, -5.0, -0.5]], requires_grad=True)
    rewards = torch.tensor([[0.7, 0.7, 0.7]])
    loss = reinforce_loss(logp, rewards, rewards.mean(dim=1))
    loss.backward()
    assert float(loss.detach()) == 0.0 and logp.grad is not None and float(logp.grad.abs().sum()) == 0.0


def test_config_rejects_degenerate_settings() -> None:
    with pytest.raises(ConfigError):
        ReinforceConfig(samples=1, baseline="mean")
    with pytest.raises(ConfigError):
        ReinforceConfig(samples=1, strategy="beam")


@pytest.mark.parametrize("baseline", ["greedy", "mean"])
def test_reinforce_raises_the_reward(baseline: str, tokenizer: Any,
                                     examples: list[ApmExample], model_factory: Any) -> None:
    """Reward 1 for programs that start with [SWITCHON]: after a few steps the greedy
    decode of every input does (a random model starts there for about 1 input in 6)."""
    model = model_factory(seed=1)
    grammar = ProgramGrammar.from_vocab(
        tokenizer.get_vocab(), vocab_size=len(tokenizer), eos_id=tokenizer.eos_token_id,
        special_ids=tokenizer.all_special_ids,
        arities=arities_from_programs(e.target for e in examples))

    def reward(example: ApmExample, text: str) -> float:
        return 1.0 if text.startswith("[SWITCHON]") else 0.0

    def greedy_reward() -> float:
        texts = predict_programs(model, tokenizer, examples, grammar=grammar, max_new_tokens=12)
        return sum(reward(e, t) for e, t in zip(examples, texts, strict=True)) / len(examples)

    start = greedy_reward()
    cfg = ReinforceConfig(batch_size=4, samples=4, baseline=baseline,  # type: ignore[arg-type]
                          max_new_tokens=12)
    result = run_loop(model, reinforce_step_fn(model, tokenizer, examples, reward, cfg, seed=0,
                                               grammar=grammar),
                      LoopConfig(steps=25, lr=1e-2, log_every=5), progress=False)
    assert start < 1.0
    assert greedy_reward() == 1.0
    assert {"reward_mean", "reward_std", "baseline"} <= set(result.curve[-1])
    assert result.curve[-1]["reward_mean"] > result.curve[0]["reward_mean"]

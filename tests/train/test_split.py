"""split_episodes: stratified by environment, seeded, novel tasks (and titles) never trained on;
held-out and novel episodes divided between validation (selection) and test (reported)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from vheval.data.episode import Episode
from vheval.errors import ConfigError
from vheval.models.train.data import split_episodes


def _ep(i: int, env: str, split: str = "in-distribution", title: str | None = None) -> Episode:
    return Episode(id=f"{env}-{i}", env_id=env, task_title=title or f"task {i}",
                   description="", program_text="[WALK] <kitchen> (1)", graph=Path("g.json"),
                   split=split)  # type: ignore[arg-type]


def _bench() -> list[Episode]:
    sizes = {"env1": 8, "env2": 6, "env3": 4, "env4": 2, "env5": 7, "env6": 1}
    eps = [_ep(i, env) for env, n in sizes.items() for i in range(n)]
    return eps + [_ep(90, "env2", "novel", "read book"), _ep(91, "env3", "novel", "nap")]


def test_every_environment_with_two_episodes_is_held_out_and_trained_on() -> None:
    eps = _bench()
    splits = split_episodes(eps, val_fraction=0.25, seed=0)
    val = Counter(e.env_id for e in splits.val + splits.test)  # every held-out episode
    train = Counter(e.env_id for e in splits.train)
    assert set(val) == {"env1", "env2", "env3", "env4", "env5"}  # env6 has one episode only
    assert set(train) == {"env1", "env2", "env3", "env4", "env5", "env6"}
    assert len(splits.val + splits.test) == round(28 * 0.25)  # 7: the total share is kept
    # largest remainder: floors 2,1,1,1,1 (env4 minimum 1) -> 6, then env5 (0.75) gets the 7th
    assert val == {"env1": 2, "env2": 1, "env3": 1, "env4": 1, "env5": 2}
    ids = [e.id for e in eps if e.split != "novel"]
    assert sorted(e.id for e in splits.train + splits.val + splits.test) == sorted(ids)
    # one novel episode per environment: each goes to test, so every env is reported
    assert splits.novel == () and [e.id for e in splits.test_novel] == ["env2-90", "env3-91"]


def test_held_out_episodes_are_divided_into_validation_and_test_by_environment() -> None:
    splits = split_episodes(_bench(), val_fraction=0.25, seed=0)
    # held out: env1 2, env2 1, env3 1, env4 1, env5 2 -> validation one of each pair,
    # the single ones to test (the reported partition covers every held-out environment)
    assert Counter(e.env_id for e in splits.val) == {"env1": 1, "env5": 1}
    assert Counter(e.env_id for e in splits.test) == {"env1": 1, "env2": 1, "env3": 1,
                                                      "env4": 1, "env5": 1}
    assert not {e.id for e in splits.val} & {e.id for e in splits.test}
    assert splits.partition("env1-0") in ("train", "validation", "test")
    record = splits.record()
    assert record["train"] == len(splits.train) and "validation" in record["selected_on"]
    assert record["test"]["novel"] == ["env2-90", "env3-91"]


def test_split_is_seeded_and_deterministic() -> None:
    eps = _bench()
    a, b = split_episodes(eps, seed=3), split_episodes(eps, seed=3)
    assert [e.id for e in a.val] == [e.id for e in b.val]
    others = {tuple(e.id for e in split_episodes(eps, seed=s).val) for s in range(6)}
    assert len(others) > 1
    # input order does not matter
    assert {e.id for e in split_episodes(eps[::-1], seed=3).val} == {e.id for e in a.val}


def test_in_distribution_episodes_with_a_novel_title_are_never_trained_on() -> None:
    eps = [*_bench(), _ep(50, "env1", title="Read book ")]
    splits = split_episodes(eps, seed=0)
    assert "env1-50" in {e.id for e in splits.val}
    assert "read book" not in {e.task_title.strip().lower() for e in splits.train}


def test_demo_split_holds_out_every_environment() -> None:
    from vheval.data import load_benchmark

    bench = load_benchmark("demo")
    splits = split_episodes(bench.episodes)
    held = {e.env_id for e in splits.val + splits.novel + splits.test + splits.test_novel}
    assert held == {e.env_id for e in bench.episodes}
    # the test partition (what the tables report) covers every environment
    assert {e.env_id for e in splits.test} == {e.env_id for e in splits.train}


def test_bad_fraction_and_zero_fraction() -> None:
    with pytest.raises(ConfigError):
        split_episodes(_bench(), val_fraction=1.0)
    assert split_episodes(_bench(), val_fraction=0.0).val == ()
    with pytest.raises(ConfigError):
        split_episodes(_bench(), validation_share=1.0)

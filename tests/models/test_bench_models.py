"""``vheval bench models`` on tiny configs: row keys, outputs equal, the naive loop measured."""

from __future__ import annotations

import json

import pytest

pytestmark = [pytest.mark.models, pytest.mark.slow]

KEYS = {"role", "model", "size", "batch", "items_per_s", "naive_items_per_s", "speedup",
        "outputs_equal", "peak_rss_mb"}


def test_bench_rows_on_tiny_configs() -> None:
    from vheval.bench.models import bench_models

    rows = bench_models("base", models=["blip", "bart", "t5"], batches=(1, 3), items=3,
                        naive_items=2, device="cpu", tiny=True)
    assert [(r.role, r.model, r.batch) for r in rows] == [
        ("sum", "blip", 1), ("sum", "blip", 3), ("apm", "bart", 1), ("apm", "bart", 3),
        ("apm", "t5", 1), ("apm", "t5", 3)]
    for r in rows:
        d = r.to_json()
        assert KEYS <= set(d)
        assert d["items_per_s"] > 0 and d["naive_items_per_s"] > 0
        assert d["speedup"] == pytest.approx(d["items_per_s"] / d["naive_items_per_s"], rel=0.02)
        assert d["outputs_equal"] is True, d  # greedy: batched == naive, token for token
        assert d["peak_rss_mb"] > 0 and d["max_new_tokens"] >= 1
    json.dumps([r.to_json() for r in rows])


def test_bench_refuses_bad_choices() -> None:
    from vheval.bench.models import bench_models
    from vheval.errors import ConfigError

    with pytest.raises(ConfigError, match="size"):
        bench_models("huge")
    with pytest.raises(ConfigError, match="unknown models"):
        bench_models("base", models=["gpt"])
    with pytest.raises(ConfigError, match="GPU"):
        bench_models("base", models=["bart"], device="cpu", dtype="float16")


def test_distinct_observations_are_computed_once() -> None:
    from pathlib import Path

    from vheval.bench.models import distinct_observation_bench, observations_of
    from vheval.data import load_benchmark
    from vheval.models import build_summarizer

    eps = list(load_benchmark("demo").episodes)[:6]
    bundled = Path(__file__).resolve().parents[2] / "checkpoints" / "sum-blip"
    captioner = build_summarizer(f"blip={bundled}")
    obs = observations_of(eps)
    out = distinct_observation_bench(obs, captioner, naive_items=2)
    distinct = len({o.image.tobytes() for o in obs})
    assert out["episodes"] == 6 and out["distinct"] == distinct
    assert out["outputs_equal"] is True


@pytest.mark.parametrize("args", [["--batches", "nan"], ["--batches", "0,8"], ["--batches", ","],
                                  ["--items", "0"], ["--naive-items", "0"]])
def test_bad_bench_sizes_are_usage_errors_not_crashes(args: list[str]) -> None:
    """A size that is not a positive integer stops with exit 2 before any model is built."""
    from typer.testing import CliRunner
    from vheval_cli.app import app

    result = CliRunner().invoke(app, ["bench", "models", "--models", "bart", *args])
    assert result.exit_code == 2, result.output
    assert "internal error" not in result.output

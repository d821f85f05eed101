"""``vheval bench models`` latent rows (SUM -> projection -> APM) on tiny configs: the row
schema, batched == naive programs, the naive loop measured in the same run."""

from __future__ import annotations

import json

import pytest

pytestmark = [pytest.mark.models, pytest.mark.slow]

KEYS = {"role", "model", "size", "batch", "items_per_s", "naive_items_per_s", "speedup",
        "outputs_equal", "peak_rss_mb"}


def _check(rows: list[object], model: str) -> None:
    assert [(r.role, r.model, r.batch) for r in rows] == [  # type: ignore[attr-defined]
        ("latent", model, 1), ("latent", model, 3)]
    for r in rows:
        d = r.to_json()  # type: ignore[attr-defined]
        assert KEYS <= set(d)
        assert d["items"] == 3 and d["items_per_s"] > 0 and d["naive_items_per_s"] > 0
        # the rates are rounded to 3 decimals, the speedup is computed before rounding: it
        # must lie within what the rounded rates allow (tiny rates on a loaded machine)
        rate, naive = d["items_per_s"], d["naive_items_per_s"]
        low = (rate - 5e-4) / (naive + 5e-4)
        high = (rate + 5e-4) / max(naive - 5e-4, 1e-9)
        assert low - 0.005 <= d["speedup"] <= high + 0.005, d
        assert d["outputs_equal"] is True, d  # greedy: batched == naive, token for token
        assert d["peak_rss_mb"] > 0
    json.dumps([r.to_json() for r in rows])  # type: ignore[attr-defined]


def test_bench_models_has_latent_rows() -> None:
    from vheval.bench.models import bench_models

    rows = bench_models("base", models=["latent"], batches=(1, 3), items=3, naive_items=3,
                        device="cpu", tiny=True)
    _check(rows, "blip+bert")  # type: ignore[arg-type]


@pytest.mark.parametrize("apm", ["bart", "t5"])
def test_latent_rows_pair_blip_with_each_apm(apm: str) -> None:
    import torch

    from vheval.bench.latent_models import latent_rows
    from vheval.models.hub_configs import repos_for

    pool = repos_for("base")
    rows = latent_rows("base", lambda a: next(s for s in pool if s.arch == a), apm=apm,
                       batches=(1, 3), items=3, naive_items=3, device="cpu",
                       dtype=torch.float32, threads=1, tiny=True)
    _check(rows, f"blip+{apm}")  # type: ignore[arg-type]


def test_latent_rows_refuse_an_unknown_apm() -> None:
    import torch

    from vheval.bench.latent_models import latent_rows
    from vheval.errors import ConfigError

    with pytest.raises(ConfigError, match="pair blip"):
        latent_rows("base", lambda a: None, apm="gpt", batches=(1,), items=1, naive_items=1,
                    device="cpu", dtype=torch.float32, threads=1, tiny=True)

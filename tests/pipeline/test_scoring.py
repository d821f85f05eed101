"""scores.json rows: the right texts in the right cells (numbers come from vheval.metrics)."""

from __future__ import annotations

from typing import Any

import pytest

from vheval.metrics import execution_summary, score_text
from vheval.pipeline.config import RunConfig
from vheval.pipeline.scoring import score_records
from vheval.program import program_to_words

GOLD = ["[WALK] <kitchen> (1)\n[GRAB] <cup> (2)", "[WALK] <bedroom> (1)\n[SIT] <bed> (3)",
        "[SWITCHON] <tv> (4)", "[OPEN] <fridge> (5)\n[CLOSE] <fridge> (5)"]
PRED = ["[WALK] <kitchen> (1)\n[GRAB] <mug> (2)", "[WALK] <bedroom> (1)", "", "[OPEN] <fridge> (5)"]


def _records() -> list[dict[str, Any]]:
    recs = []
    for i, (gold, pred) in enumerate(zip(GOLD, PRED, strict=True)):
        recs.append({
            "episode_id": f"ep{i}", "env_id": "env1" if i < 2 else "env2", "seed": 0,
            "split": "novel" if i == 3 else "in-distribution",
            "gold_program": gold, "predicted_program": pred,
            "summary": f"i am in room {i}" if i != 2 else None,
            "reference_summary": f"i am in the room number {i}",
            "executable": i == 0, "exec_rate": [1.0, 0.5, 0.0, 1.0][i],
            "success": [True, False, None, False][i], "gcr": [1.0, 0.5, None, 0.0][i],
            "error_category": [None, "precondition:not_close", "empty_output", "missing_step"][i],
            "failure_stage": [None, "execution", "action", "execution"][i],
        })
    return recs


def _rows(scores: dict[str, Any], **where: Any) -> dict[str, Any]:
    return {r["metric"]: r for r in scores["rows"]
            if all(r[k] == v for k, v in where.items())}


@pytest.mark.java
def test_cells_per_env_and_split_use_their_own_references() -> None:
    recs = _records()
    cfg = RunConfig(sum="oracle", apm="retrieval", metrics=("Bleu_1", "ROUGE_L", "CIDEr"),
                    cider_scope="env")
    scores = score_records(recs, cfg, name="t")
    assert scores["schema_version"] == 1 and scores["cider_scope"] == "env"
    assert scores["config"]["sum"] == "oracle" and scores["config"]["seeds"] == [0]
    env1 = [r for r in recs if r["env_id"] == "env1"]
    want = score_text({r["episode_id"]: [program_to_words(r["gold_program"])] for r in env1},
                      {r["episode_id"]: program_to_words(r["predicted_program"]) for r in env1},
                      metrics="Bleu_1,ROUGE_L,CIDEr")
    got = _rows(scores, env="env1", seed=0, split="all", target="program")
    assert {m: got[m]["value"] for m in want if m != "CIDEr"} == pytest.approx(
        {m: v for m, v in want.items() if m != "CIDEr"}, abs=1e-12)
    # two documents are below the env scope's threshold: n/a, never log(2)-weighted noise
    assert got["CIDEr"]["n"] == 2 and got["CIDEr"]["value"] is None
    # caption: a missing summary scores as the empty string, never dropped
    cap = _rows(scores, env="all", seed=0, split="all", target="caption")
    assert cap["Bleu_1"]["n"] == 4
    # splits: only the splits present appear
    assert _rows(scores, env="all", split="novel", target="execution")["executable"]["n"] == 1
    assert not _rows(scores, env="env1", split="novel")
    # execution rows equal execution_summary over the same records
    ex = execution_summary(recs)
    got_ex = _rows(scores, env="all", seed=0, split="all", target="execution")
    for metric in ("exec_rate", "executable", "success", "gcr"):
        assert got_ex[metric]["value"] == pytest.approx(ex[metric])
    assert got_ex["error:precondition:not_close"]["value"] == pytest.approx(0.25)
    assert got_ex["failure_stage:execution"]["value"] == pytest.approx(0.5)
    # per-episode items for paired tests
    items = [i for i in scores["items"] if i["target"] == "program" and i["metric"] == "Bleu_1"]
    assert sorted(i["episode_id"] for i in items) == ["ep0", "ep1", "ep2", "ep3"]


def test_reference_source_says_when_captions_are_scored_against_the_oracle() -> None:
    from vheval.data import Episode, GraphRef
    from vheval.pipeline.selection import reference_source, reference_summaries

    def ep(meta: dict[str, object]) -> Episode:
        return Episode("e", "env1", "t", "d", "", GraphRef("/g.json"), meta=meta)

    def oracle(graph: dict[str, object]) -> str:
        return "oracle text"

    assert reference_source(ep({"reference_summaries": ["a kitchen"]})) == "authored"
    assert reference_source(ep({"reference_summaries": ["  "]})) == "oracle-text"
    assert reference_source(ep({})) == "oracle-text"
    assert reference_summaries(ep({}), {}, oracle) == ("oracle text",)

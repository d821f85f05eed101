"""CIDEr's IDF scope in scores.json (``cider_scope = split | env``), on real VirtualHome programs.

Records: the original programs of ``reference_verdicts_vh_dataset.jsonl`` as gold, spread over
environments of 1, 2, 4, 9 and 12 episodes (the demo's test partition has environments of one
episode), each scored behind four APMs: ``gold`` (the gold program), ``noop`` (empty), the real
mutated program of the same file, and another episode's program. pycocoevalcap is called
directly (PTBTokenizer, then ``Cider``) for the reference values.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vheval.pipeline import cider_scope
from vheval.pipeline.config import RunConfig
from vheval.pipeline.scoring import ScoreJob, score_many
from vheval.program import program_to_words

pytestmark = [pytest.mark.java, pytest.mark.slow]

ENV_SIZES = (1, 2, 4, 9, 12)
TOL = 1e-12


def _steps(text: str) -> str:
    return "\n".join(ln for ln in text.split("\n")[2:] if ln.strip())


@pytest.fixture(scope="module")
def programs(shared_vh: Path) -> list[tuple[str, str, str]]:
    """``(id, gold program, a real mutation of it)`` for the first programs with a mutation."""
    recs = [json.loads(x) for x in (shared_vh / "reference_verdicts_vh_dataset.jsonl")
            .read_text(encoding="utf-8").splitlines() if x.strip()]
    originals = {r["program_file"]: r for r in recs if r["mutation"] is None}
    out: list[tuple[str, str, str]] = []
    seen: set[str] = set()
    for rec in recs:
        orig = originals.get(rec["program_file"])
        if rec["mutation"] is None or orig is None or rec["program_file"] in seen:
            continue
        seen.add(rec["program_file"])
        out.append((Path(rec["program_file"]).stem, _steps(orig["program_text"]),
                    _steps(rec["program_text"])))
        if len(out) == sum(ENV_SIZES):
            break
    assert len(out) == sum(ENV_SIZES)
    return out


def _records(programs: list[tuple[str, str, str]], apm: str) -> list[dict[str, Any]]:
    envs = [f"env{i + 1}" for i, size in enumerate(ENV_SIZES) for _ in range(size)]
    recs = []
    for i, ((ep, gold, mutated), env) in enumerate(zip(programs, envs, strict=True)):
        pred = {"gold": gold, "noop": "", "mutated": mutated,
                "other": programs[(i + 1) % len(programs)][1]}[apm]
        recs.append({
            "episode_id": ep, "env_id": env, "seed": 0,
            "split": "novel" if i % 3 == 0 else "in-distribution",
            "gold_program": gold, "predicted_program": pred,
            "summary": "i am in the kitchen", "reference_summary": "i am in the kitchen",
            "executable": True, "exec_rate": 1.0, "success": False, "gcr": 0.0,
            "error_category": None, "failure_stage": None,
        })
    return recs


APMS = ("gold", "noop", "mutated", "other")


def _cider_cells(scores: dict[str, Any]) -> dict[tuple[str, str], float | None]:
    return {(r["env"], r["split"]): r["value"] for r in scores["rows"]
            if r["target"] == "program" and r["metric"] == "CIDEr"}


@pytest.fixture(scope="module")
def scored(programs: list[tuple[str, str, str]]) -> dict[tuple[str, str], dict[str, Any]]:
    keys = [(scope, apm) for scope in cider_scope.CIDER_SCOPES for apm in APMS]
    jobs = [ScoreJob(_records(programs, apm),
                     RunConfig(sum="oracle", apm="gold", metrics=("Bleu_1", "CIDEr"),
                               cider_scope=scope), apm) for scope, apm in keys]
    return dict(zip(keys, score_many(jobs), strict=True))  # one tokenizer pass


@pytest.mark.parametrize("scope", cider_scope.CIDER_SCOPES)
def test_gold_is_the_maximum_of_every_cider_cell(scored: Any, scope: str) -> None:
    gold = _cider_cells(scored[(scope, "gold")])
    assert scored[(scope, "gold")]["cider_scope"] == scope
    for apm in APMS[1:]:
        other = _cider_cells(scored[(scope, apm)])
        assert other.keys() == gold.keys()
        for cell, value in other.items():
            if value is None:
                assert gold[cell] is None, (scope, apm, cell)
                continue
            assert gold[cell] is not None and gold[cell] >= value, (scope, apm, cell)
            if apm == "noop":
                assert value == 0.0
    # the gold program scores above zero wherever a value is printed
    assert all(v is None or v > 0 for v in gold.values())


def test_split_scope_scores_a_one_episode_environment(scored: Any) -> None:
    gold = _cider_cells(scored[("split", "gold")])
    assert all(v is not None for v in gold.values())
    assert gold[("env1", "all")] > 1.0  # per-env IDF would give log(1) = 0 here
    assert scored[("split", "gold")]["cider_min_documents"] is None


def test_env_scope_is_na_below_the_documents_threshold(scored: Any) -> None:
    doc = scored[("env", "mutated")]
    assert doc["cider_min_documents"] == cider_scope.MIN_IDF_DOCUMENTS
    assert "CIDEr" in doc["unavailable"]
    ns = {(r["env"], r["split"]): r["n"] for r in doc["rows"] if r["metric"] == "CIDEr"}
    cells = _cider_cells(doc)
    assert any(n < cider_scope.MIN_IDF_DOCUMENTS for n in ns.values())
    for cell, value in cells.items():
        assert (value is None) == (ns[cell] < cider_scope.MIN_IDF_DOCUMENTS), cell
    # other metrics of those cells are still scored
    assert all(r["value"] is not None for r in doc["rows"] if r["metric"] == "Bleu_1")


Tokens = tuple[dict[str, list[str]], dict[str, list[str]]]


def _tokenize(recs: list[dict[str, Any]]) -> Tokens:
    """pycocoevalcap's PTBTokenizer on the gold and predicted program words (one JVM each)."""
    from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer

    tok = PTBTokenizer()
    gts = tok.tokenize({r["episode_id"]: [{"caption": program_to_words(r["gold_program"])}]
                        for r in recs})
    res = tok.tokenize({r["episode_id"]: [{"caption": program_to_words(r["predicted_program"])}]
                        for r in recs})
    return gts, res


def _pycoco_cider(tokens: Tokens, ids: list[str]) -> tuple[float, dict[str, float]]:
    """pycocoevalcap's Cider over the documents ``ids`` (one compute_score call)."""
    from pycocoevalcap.cider.cider import Cider

    gts, res = ({k: side[k] for k in ids} for side in tokens)
    score, items = Cider().compute_score(gts, res)
    return float(score), dict(zip(gts, (float(x) for x in items), strict=True))


@pytest.mark.parametrize("apm", ["mutated", "other"])
def test_cider_equals_pycocoevalcap_on_the_same_corpus(programs: Any, scored: Any,
                                                       apm: str) -> None:
    import numpy as np

    recs = _records(programs, apm)
    tokens = _tokenize(recs)
    corpus, items = _pycoco_cider(tokens, [r["episode_id"] for r in recs])
    split_cells = _cider_cells(scored[("split", apm)])
    env_cells = _cider_cells(scored[("env", apm)])
    assert abs(split_cells[("all", "all")] - corpus) <= TOL
    for (env, split), value in split_cells.items():
        members = [r for r in recs if env in ("all", r["env_id"])
                   and split in ("all", r["split"])]
        want = float(np.mean([items[r["episode_id"]] for r in members]))
        assert value is not None and abs(value - want) <= TOL, (env, split)
        # env scope: the cell's own corpus, as pycocoevalcap scores it alone
        if len(members) >= cider_scope.MIN_IDF_DOCUMENTS:
            own, _ = _pycoco_cider(tokens, [r["episode_id"] for r in members])
            assert env_cells[(env, split)] is not None
            assert abs(env_cells[(env, split)] - own) <= TOL, (env, split)


def test_cider_scope_is_a_run_setting_in_the_identity() -> None:
    from vheval.errors import ConfigError

    split, env = RunConfig(), RunConfig(cider_scope="env")
    assert split.cider_scope == "split" and split.config_hash() != env.config_hash()
    assert RunConfig.from_mapping({"cider-scope": "env"}).cider_scope == "env"
    with pytest.raises(ConfigError, match="cider_scope"):
        RunConfig(cider_scope="per-env")

"""Fixtures for the metrics tests: real VirtualHome text pairs and pycocoevalcap reference scores.

Pairs: for each mutated program of ``reference_verdicts_vh_dataset.jsonl`` (a dropped or swapped
step, a replaced verb or object, broken syntax), refs = the original program's action words and
its description, hyp = the mutated program's action words (or raw text where nothing parses);
every fifth hyp is a deterministically perturbed description instead (case, punctuation, a word
dropped). The reference scores call pycocoevalcap's PTBTokenizer and each scorer directly.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

N_PAIRS = 300
N_CELLS = 7

_VERB = re.compile(r"\[([A-Za-z_]+)\]")
_OBJ = re.compile(r"<([^>]+)>")


def program_words(step_lines: list[str]) -> str:
    """``[WALK] <dining_room> (1.201)`` lines -> ``walk dining room`` words (raw text if none)."""
    words: list[str] = []
    for line in step_lines:
        verb = _VERB.search(line)
        if verb:
            words.append(verb.group(1).lower())
        words.extend(o.replace("_", " ").lower() for o in _OBJ.findall(line))
    return " ".join(words) if words else " ".join(step_lines)


def _split(text: str) -> tuple[str, str, list[str]]:
    lines = text.split("\n")
    steps = [ln for ln in lines[2:] if ln.strip()]
    return lines[0], lines[1] if len(lines) > 1 else "", steps


def _perturb(description: str, i: int) -> str:
    words = description.split()
    if i % 3 == 0 and len(words) > 3:
        del words[len(words) // 2]
    elif i % 3 == 1:
        words = [w.upper() if j % 2 else w for j, w in enumerate(words)]
    return " ".join(words) + ("!" if i % 2 else " ...")


@pytest.fixture(scope="session")
def vh_pairs(shared_vh: Path) -> list[tuple[str, list[str], str]]:
    """``(id, refs, hyp)`` triples built from real VirtualHome programs (deterministic)."""
    recs = [json.loads(x) for x in (shared_vh / "reference_verdicts_vh_dataset.jsonl")
            .read_text(encoding="utf-8").splitlines() if x.strip()]
    originals = {r["program_file"]: r for r in recs if r["mutation"] is None}
    pairs: list[tuple[str, list[str], str]] = []
    for i, rec in enumerate(r for r in recs if r["mutation"] is not None):
        orig = originals.get(rec["program_file"])
        if orig is None:
            continue
        _, desc, steps = _split(orig["program_text"])
        refs = [program_words(steps), desc]
        hyp = _perturb(desc, i) if i % 5 == 4 else program_words(
            [ln for ln in rec["program_text"].split("\n") if ln.strip()])
        pairs.append((f"{rec['program_file']}#{rec['mutation']}#{i}", refs, hyp))
        if len(pairs) == N_PAIRS:
            break
    return pairs


Cells = dict[str, tuple[dict[str, list[str]], dict[str, str]]]


@pytest.fixture(scope="session")
def vh_cells(vh_pairs: list[tuple[str, list[str], str]]) -> Cells:
    """The pairs split into ``N_CELLS`` cells (like environments of a table)."""
    cells: Cells = {}
    for i, (k, refs, hyp) in enumerate(vh_pairs):
        refs_c, hyps_c = cells.setdefault(f"cell{i % N_CELLS}", ({}, {}))
        refs_c[k] = refs
        hyps_c[k] = hyp
    return cells


def reference_scores(refs: dict[str, list[str]], hyps: dict[str, str], meteor: Any
                     ) -> dict[str, tuple[float, list[float]]]:
    """pycocoevalcap called directly: PTBTokenizer on gts and res, then each scorer."""
    from pycocoevalcap.bleu.bleu import Bleu
    from pycocoevalcap.cider.cider import Cider
    from pycocoevalcap.rouge.rouge import Rouge
    from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer

    tok = PTBTokenizer()
    gts = tok.tokenize({k: [{"caption": r} for r in v] for k, v in refs.items()})
    res = tok.tokenize({k: [{"caption": hyps[k]}] for k in refs})
    out: dict[str, tuple[float, list[float]]] = {}
    bleu, bleus = Bleu(4).compute_score(gts, res, verbose=0)
    for n in range(4):
        out[f"Bleu_{n + 1}"] = (bleu[n], list(bleus[n]))
    score, scores = meteor.compute_score(gts, res)
    out["METEOR"] = (score, list(scores))
    score, scores = Rouge().compute_score(gts, res)
    out["ROUGE_L"] = (score, list(scores))
    score, scores = Cider().compute_score(gts, res)
    out["CIDEr"] = (score, list(scores))
    return out


@pytest.fixture(scope="session")
def reference_meteor() -> Any:
    """pycocoevalcap's own Meteor (one JVM for the session: it is stateless between calls)."""
    from pycocoevalcap.meteor.meteor import Meteor

    m = Meteor()
    yield m
    m.__del__()


@pytest.fixture(scope="session")
def vh_reference(vh_cells: Cells, reference_meteor: Any
                 ) -> dict[str, dict[str, tuple[float, list[float]]]]:
    """pycocoevalcap's scores of every cell (computed once per session)."""
    return {name: reference_scores(refs, hyps, reference_meteor)
            for name, (refs, hyps) in vh_cells.items()}

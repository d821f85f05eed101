"""vheval's text metrics equal pycocoevalcap's (tokenizer + each scorer called directly) to 1e-12.

Inputs: ~300 real VirtualHome program/description pairs in 7 cells (see conftest.py).
"""

from __future__ import annotations

from typing import Any

import pytest

from vheval.metrics import CIDER_SCOPE, score_grid_detailed, score_text

pytestmark = pytest.mark.java

TOL = 1e-12
KEYS = ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "METEOR", "ROUGE_L", "CIDEr")


@pytest.fixture(scope="session")
def vh_grid(vh_cells: Any) -> Any:
    return score_grid_detailed(vh_cells, metrics="Bleu,METEOR,ROUGE_L,CIDEr")


def test_pairs_are_real_and_plentiful(vh_pairs: Any, vh_cells: Any) -> None:
    assert len(vh_pairs) == 300
    assert len(vh_cells) == 7
    assert all(len(refs) == 2 and refs[0] and refs[1] for _, refs, _ in vh_pairs)


@pytest.mark.parametrize("key", KEYS)
def test_corpus_scores_equal_pycocoevalcap(vh_grid: Any, vh_reference: Any, key: str) -> None:
    diffs = [abs(vh_grid[c].corpus[key] - vh_reference[c][key][0]) for c in vh_reference]
    assert max(diffs) <= TOL, (key, diffs)


@pytest.mark.parametrize("key", KEYS)
def test_item_scores_equal_pycocoevalcap(vh_grid: Any, vh_reference: Any, key: str) -> None:
    for cell, ref in vh_reference.items():
        ours = vh_grid[cell].items[key]
        assert len(ours) == len(ref[key][1])
        assert max(abs(a - b) for a, b in zip(ours, ref[key][1], strict=True)) <= TOL, cell


def test_scores_are_not_degenerate(vh_grid: Any) -> None:
    # a guard against trivially equal numbers (all zeros, all ones)
    for scores in vh_grid.values():
        assert 0.2 < scores.corpus["Bleu_1"] < 1.0
        assert 0.0 < scores.corpus["METEOR"] < 1.0
        assert 0.0 < scores.corpus["CIDEr"]
        assert scores.cider_scope == CIDER_SCOPE == "cell"


def test_score_text_equals_one_cell_of_the_grid(vh_cells: Any, vh_reference: Any) -> None:
    refs, hyps = vh_cells["cell3"]
    got = score_text(refs, hyps, metrics=["Bleu_4", "CIDEr", "METEOR"])
    assert list(got) == ["Bleu_4", "METEOR", "CIDEr"]
    for key in got:
        assert abs(got[key] - vh_reference["cell3"][key][0]) <= TOL


def test_cider_idf_is_per_cell(vh_cells: Any, vh_reference: Any) -> None:
    # scoring two cells together (one IDF over both) differs from each cell's own IDF
    (r0, h0), (r1, h1) = vh_cells["cell0"], vh_cells["cell1"]
    merged = score_text({**r0, **r1}, {**h0, **h1}, metrics="CIDEr")["CIDEr"]
    per_cell = [vh_reference["cell0"]["CIDEr"][0], vh_reference["cell1"]["CIDEr"][0]]
    assert merged is not None
    assert all(abs(merged - x) > 1e-6 for x in per_cell)


def test_one_tokenizer_pass_and_one_meteor_jvm_for_a_grid(monkeypatch: pytest.MonkeyPatch,
                                                          vh_cells: Any) -> None:
    from vheval.metrics import java as J

    calls: list[int] = []
    real = J.ptb_tokenize

    def counting(lines: Any, **kw: Any) -> Any:
        calls.append(len(lines))
        return real(lines, **kw)

    monkeypatch.setattr(J, "ptb_tokenize", counting)
    session = J.meteor_session()
    session.score([("warm up", ["warm up"])])
    starts = session.starts
    small = {k: v for k, v in list(vh_cells.items())[:4]}
    got = score_grid_detailed(small, metrics="METEOR,CIDEr")
    assert len(got) == 4
    n_lines = sum(len(r) + 1 for refs, _ in small.values() for r in refs.values())
    assert calls == [n_lines]
    assert session.starts == starts

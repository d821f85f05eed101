"""pycocoevalcap's traps (observed with pycocoevalcap 1.2 + Java 17) that vheval must avoid."""

from __future__ import annotations

import time
from typing import Any

import pytest

from vheval.errors import ConfigError, MetricInputError
from vheval.metrics import (
    METRIC_KEYS,
    normalize_text,
    resolve_metrics,
    score_grid_detailed,
    score_text,
)
from vheval.metrics import java as J

SEPARATORS = {"CR": "\r", "CRLF": "\r\n", "LF": "\n", "LS": "\u2028", "PS": "\u2029",
              "VT": "\x0b", "FF": "\x0c", "NEL": "\x85"}
REFS = {
    "a": ["walk to the kitchen and open the fridge", "go to kitchen open fridge"],
    "b": ["grab the cup and put it in the sink", "put cup in sink"],
    "c": ["switch on the tv and sit on the sofa", "watch tv on the sofa"],
    "d": ["walk to bathroom and wash hands", "wash your hands in the bathroom"],
}
HYPS = {"a": "walk to kitchen open the fridge", "b": "grab cup put cup in sink",
        "c": "switch on tv sit on sofa", "d": "walk bathroom wash hands"}
TEXT_KEYS = ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "METEOR", "ROUGE_L", "CIDEr")


def _with_separator(sep: str) -> tuple[dict[str, list[str]], dict[str, str]]:
    hyps = dict(HYPS)
    hyps["a"] = hyps["a"].replace(" open ", f"{sep}open ")  # a separator inside the first hyp
    refs = {k: list(v) for k, v in REFS.items()}
    refs["b"][0] = refs["b"][0].replace(" and ", f" and{sep}")
    return refs, hyps


@pytest.fixture(scope="module")
def separator_grid() -> Any:
    cells = {name: _with_separator(sep) for name, sep in SEPARATORS.items()}
    cells["clean"] = (REFS, HYPS)
    return score_grid_detailed(cells, metrics="Bleu,METEOR,ROUGE_L,CIDEr")


@pytest.mark.java
@pytest.mark.parametrize("name", sorted(SEPARATORS))
def test_line_separators_never_shift_hypotheses(separator_grid: Any, name: str) -> None:
    clean, got = separator_grid["clean"], separator_grid[name]
    for key in TEXT_KEYS:
        assert got.corpus[key] == clean.corpus[key], key
        assert got.items[key] == clean.items[key], key


@pytest.mark.java
def test_pycocoevalcap_itself_shifts_on_cr() -> None:
    """The trap is real: pycocoevalcap's tokenizer misaligns on "\\r" (vheval's test is sensitive)."""
    from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer

    out = PTBTokenizer().tokenize({"a": [{"caption": "one\rtwo"}], "b": [{"caption": "three"}]})
    assert out["b"] != ["three"]


def test_normalize_text_covers_every_separator() -> None:
    for sep in SEPARATORS.values():
        assert normalize_text(f"x{sep}y").split() == ["x", "y"]
        assert "".join(normalize_text(f"x{sep}y").splitlines()) == normalize_text(f"x{sep}y")


def test_ids_in_hyps_not_in_refs_are_named() -> None:
    hyps = {**HYPS, "zz-1": "walk", "zz-2": "run"}
    with pytest.raises(MetricInputError) as err:
        score_text(REFS, hyps, metrics="Bleu")
    assert "'zz-1'" in str(err.value) and "'zz-2'" in str(err.value)
    assert "no references" in str(err.value)


def test_ids_in_refs_without_hyps_are_named() -> None:
    hyps = {k: v for k, v in HYPS.items() if k != "c"}
    with pytest.raises(MetricInputError, match=r"no hypothesis.*'c'"):
        score_text(REFS, hyps, metrics="Bleu")


def test_grid_errors_name_the_cell() -> None:
    with pytest.raises(MetricInputError, match=r"cell 'env2'.*'x'"):
        score_grid_detailed({"env1": (REFS, HYPS), "env2": (REFS, {**HYPS, "x": "y"})},
                            metrics="Bleu")


@pytest.mark.parametrize("bad", [{"a": []}, {"a": "a string, not a list"}, {"a": [3]}])
def test_malformed_refs(bad: Any) -> None:
    with pytest.raises(MetricInputError, match="'a'"):
        score_text(bad, {"a": "walk"}, metrics="Bleu")


def test_malformed_hyps() -> None:
    with pytest.raises(MetricInputError, match="one string"):
        score_text({"a": ["x"]}, {"a": ["one", "two"]}, metrics="Bleu")
    with pytest.raises(MetricInputError, match="nothing to score"):
        score_text({}, {}, metrics="Bleu")


def test_metric_names() -> None:
    assert resolve_metrics(None) == METRIC_KEYS
    assert resolve_metrics("Bleu,CIDEr") == ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "CIDEr")
    assert resolve_metrics(["SPICE", "rouge_l", "Bleu_2"]) == ("Bleu_2", "ROUGE_L", "SPICE")
    assert resolve_metrics("meteor, cider-d") == ("METEOR", "CIDEr")
    with pytest.raises(ConfigError, match="BLEURT"):
        resolve_metrics("BLEURT")


@pytest.mark.java
def test_empty_and_punctuation_only_hyps_score_zero() -> None:
    refs = {"a": ["walk to the kitchen"], "b": ["grab the cup"], "c": ["open the fridge"]}
    hyps = {"a": "", "b": "... !!! ,", "c": "  "}
    got = score_grid_detailed({"x": (refs, hyps)}, metrics="Bleu,METEOR,ROUGE_L,CIDEr")["x"]
    for key in TEXT_KEYS:
        assert got.corpus[key] is not None and abs(got.corpus[key]) < 1e-9, key
        assert all(abs(s) < 1e-9 for s in got.items[key]), key


@pytest.mark.java
def test_punctuation_only_refs_do_not_crash_cider() -> None:
    got = score_text({"a": ["..."], "b": ["!"]}, {"a": "walk", "b": "run"}, metrics="CIDEr")
    assert got == {"CIDEr": 0.0}


@pytest.mark.java
def test_long_hypothesis_does_not_hang() -> None:
    refs = {"a": ["walk to the kitchen"], "b": ["grab the cup"]}
    # just under the default cap on characters per text (vheval.limits: 20,000)
    hyps = {"a": " ".join(["walk", "to", "the", "kitchen", "now"] * 800), "b": "grab the cup"}
    start = time.monotonic()
    got = score_text(refs, hyps, metrics="Bleu,METEOR,ROUGE_L,CIDEr")
    assert time.monotonic() - start < 60
    assert all(got[k] is not None for k in got)
    assert got["METEOR"] is not None and 0.0 < got["METEOR"] < 1.0


@pytest.mark.java
def test_non_ascii_survives() -> None:
    assert J.ptb_tokenize(["Café Ünïcode 中文 ñandú"]) == ["café ünïcode 中文 ñandú"]
    got = score_text({"a": ["der Kühlschrank öffnen"], "b": ["café au lait"]},
                     {"a": "der Kühlschrank öffnen", "b": "café au lait"},
                     metrics="Bleu,METEOR,ROUGE_L")
    assert got["Bleu_1"] == pytest.approx(1.0) and got["ROUGE_L"] == pytest.approx(1.0)
    assert got["METEOR"] is not None and got["METEOR"] > 0.9


@pytest.mark.java
def test_pipes_do_not_break_meteors_protocol() -> None:
    # "|||" separates fields of METEOR's stdio protocol; the PTB tokenizer splits it into "|"s
    got = score_grid_detailed({"x": ({"a": ["walk ||| to kitchen"], "b": ["grab cup"]},
                                     {"a": "walk ||| to ||| kitchen", "b": "grab cup"})},
                              metrics="METEOR")["x"]
    assert got.items["METEOR"][1] == pytest.approx(1.0, abs=0.01)
    assert 0.0 < got.items["METEOR"][0] < 1.0

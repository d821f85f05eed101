"""The CI gate: deltas, paired bootstrap over episodes, verdicts and exit codes."""

from __future__ import annotations

import copy
import json
import random
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner
from vheval_cli.app import app

from vheval.errors import ConfigError
from vheval.report.compare import compare_runs, render_comparison_markdown

from .conftest import make_records

runner = CliRunner()


def _records(quality: float, seed: int = 0) -> list[dict[str, object]]:
    return make_records(("env1", "env2"), (0, 1), 30, random.Random(seed), quality=quality)


def _row(result, metric: str, env: str = "all", target: str = "execution"):
    return next(r for r in result.rows if (r.target, r.metric, r.env) == (target, metric, env))


def test_identical_runs_pass(make_run) -> None:
    recs = _records(0.6)
    a = make_run("a", records=recs, seed=1)
    b = make_run("b", records=copy.deepcopy(recs), seed=1)
    result = compare_runs(a, b)
    assert result.ok and result.paired
    row = _row(result, "exec_rate")
    assert row.delta == 0.0 and row.low == 0.0 and row.high == 0.0
    assert row.method == "paired-bootstrap" and row.verdict == "same"
    assert row.n == 60  # 2 envs x 30 episodes, seeds averaged per episode


def test_delta_and_interval_match_independent_computation(make_run) -> None:
    base_recs, cur_recs = _records(0.8, 1), _records(0.3, 2)
    a, b = make_run("a", records=base_recs), make_run("b", records=cur_recs)
    result = compare_runs(a, b, seed=7, n_resamples=2000)
    row = _row(result, "exec_rate", "env1")
    per_ep: dict[str, list[float]] = {}
    for recs, side in ((base_recs, 0), (cur_recs, 1)):
        for r in recs:
            if r["env_id"] == "env1":
                per_ep.setdefault(str(r["episode_id"]), [[], []])[side].append(r["exec_rate"])
    diffs = np.array([np.mean(c) - np.mean(b) for b, c in per_ep.values()])
    assert row.delta == pytest.approx(diffs.mean(), abs=1e-12)
    assert row.low is not None and row.high is not None
    assert row.low < diffs.mean() < row.high
    # a big drop: significant regression, and the CLI lists it
    assert row.verdict == "regression" and not result.ok
    scores = json.loads((a / "scores.json").read_text())["rows"]
    mean_scores = np.mean([r["value"] for r in scores if r["env"] == "env1" and r["split"] ==
                           "all" and r["metric"] == "exec_rate"])
    assert row.baseline == pytest.approx(mean_scores, abs=1e-12)


def test_tolerance_and_significance(make_run) -> None:
    a = make_run("a", records=_records(0.8, 1))
    b = make_run("b", records=_records(0.3, 2))
    assert compare_runs(a, b, metrics=["exec_rate"], tolerance=0.9).ok
    # one episode of 60 worse: delta < 0, but the interval reaches 0 (the episode is left out
    # of ~37% of resamples), so it is "worse" yet not a significant regression
    recs = _records(0.6)
    changed = copy.deepcopy(recs)
    for r in changed:
        if r["episode_id"] == "env1-ep0":
            r["exec_rate"] = max(0.0, float(r["exec_rate"]) - 1 / 3)
    res = compare_runs(make_run("c", records=recs), make_run("d", records=changed),
                       metrics=["exec_rate"])
    row = _row(res, "exec_rate")
    assert row.delta is not None and row.delta < 0
    assert row.high == 0.0 and row.verdict == "worse" and res.ok


def test_corpus_metrics_are_delta_only_and_stated(make_run) -> None:
    recs = _records(0.6)
    a = make_run("a", records=recs, seed=1)
    b = make_run("b", records=copy.deepcopy(recs), seed=2)
    result = compare_runs(a, b, metrics=["program.Bleu_4"])
    row = _row(result, "Bleu_4", target="program")
    assert row.method == "delta-only" and "corpus-level" in row.note and row.low is None


def test_scores_only_is_delta_only(make_run) -> None:
    recs = _records(0.6)
    a = make_run("a", records=recs, seed=1)
    b = make_run("b", records=copy.deepcopy(recs), seed=1)
    result = compare_runs(a / "scores.json", b)
    assert not result.paired and "delta only" in result.note
    assert all(r.method == "delta-only" for r in result.rows)
    assert result.ok


def test_unavailable_metric_is_na_not_regression(make_run) -> None:
    recs = _records(0.6)
    result = compare_runs(make_run("a", records=recs), make_run("b", records=recs),
                          metrics=["SPICE"])
    assert {r.verdict for r in result.rows} == {"n/a"} and result.ok


def test_error_shares_lower_is_better(make_run) -> None:
    a = make_run("a", records=_records(0.3, 1))
    b = make_run("b", records=_records(0.9, 2))
    res = compare_runs(a, b, metrics=["error:parse_error"])
    row = _row(res, "error:parse_error")
    assert not row.higher_is_better and row.delta is not None and row.delta < 0
    assert row.verdict in ("improved", "same")


def test_different_episodes_is_usage_error(make_run) -> None:
    recs = _records(0.6)
    a = make_run("a", records=recs)
    b = make_run("b", records=recs[:-3])
    with pytest.raises(ConfigError, match="different episodes"):
        compare_runs(a, b)
    out = runner.invoke(app, ["compare", str(a), str(b)])
    assert out.exit_code == 2, out.output
    # scores only: n differs
    with pytest.raises(ConfigError, match="different episodes"):
        compare_runs(a / "scores.json", b / "scores.json")


def test_scores_only_different_envs_or_seeds(make_run) -> None:
    a = make_run("a", envs=("env1", "env2"))
    b = make_run("b", envs=("env1", "env3"))
    with pytest.raises(ConfigError, match="different environments"):
        compare_runs(a / "scores.json", b / "scores.json")
    c = make_run("c", envs=("env1", "env2"), seeds=(0, 5))
    with pytest.raises(ConfigError, match="different seeds"):
        compare_runs(a / "scores.json", c / "scores.json")


def test_unknown_metric_is_usage_error(make_run) -> None:
    a = make_run("a", records=_records(0.6))
    out = runner.invoke(app, ["compare", str(a), str(a), "--metric", "nope"])
    assert out.exit_code == 2 and "nope" in out.output


def test_cli_exit_codes_and_markdown(make_run, tmp_path: Path) -> None:
    good = make_run("good", records=_records(0.8, 1))
    bad = make_run("bad", records=_records(0.3, 2))
    same = runner.invoke(app, ["compare", str(good), str(good), "--metric", "exec_rate"])
    assert same.exit_code == 0, same.output
    md = tmp_path / "summary.md"
    worse = runner.invoke(app, ["compare", str(good), str(bad), "--metric", "exec_rate",
                                "--markdown", str(md)])
    assert worse.exit_code == 1
    assert "execution.exec_rate@all" in worse.output
    text = md.read_text()
    assert "regression" in text and "| execution | exec\\_rate | all |" in text
    missing = runner.invoke(app, ["compare", str(tmp_path / "nope"), str(good)])
    assert missing.exit_code == 2


def test_markdown_rendering(make_run) -> None:
    recs = _records(0.6)
    res = compare_runs(make_run("a", records=recs), make_run("b", records=recs),
                       metrics=["exec_rate"], seed=3)
    md = render_comparison_markdown(res)
    assert md.startswith("## vheval compare: no regression")
    assert "seed 3" in md and "[+0.00, +0.00]" in md


def test_same_seed_same_interval(make_run) -> None:
    a = make_run("a", records=_records(0.7, 1))
    b = make_run("b", records=_records(0.6, 2))
    r1, r2 = compare_runs(a, b, seed=5), compare_runs(a, b, seed=5)
    assert r1 == r2


def test_text_metric_interval_only_when_corpus_is_mean_of_items(make_run) -> None:
    recs = _records(0.6)
    a = make_run("a", records=recs, seed=1, items=True)
    b = make_run("b", records=copy.deepcopy(recs), seed=2, items=True)
    res = compare_runs(a, b, metrics=["program.ROUGE_L", "program.Bleu_4"], seed=1)
    rouge = _row(res, "ROUGE_L", target="program")
    assert rouge.method == "paired-bootstrap" and rouge.n == 60
    scores = {p: json.loads((p / "scores.json").read_text()) for p in (a, b)}

    def corpus(p: Path) -> float:
        vals = [r["value"] for r in scores[p]["rows"] if r["env"] == r["split"] == "all"
                and r["target"] == "program" and r["metric"] == "ROUGE_L"]
        return float(np.mean(vals))

    assert rouge.delta == pytest.approx(corpus(b) - corpus(a), abs=1e-12)
    assert rouge.low is not None and rouge.low <= rouge.delta <= (rouge.high or 0.0)
    bleu = _row(res, "Bleu_4", target="program")
    assert bleu.method == "delta-only" and bleu.low is None
    assert _row(res, "ROUGE_L", "env1", "program").method == "delta-only"


def _trials(make_run, prefix: str, qualities: list[float], seed: int) -> list[Path]:
    return [make_run(f"{prefix}{i}", apm=f"bart=ck/{prefix}/seed-{i}",
                     records=make_records(("env1", "env2"), (0,), 30, random.Random(seed + i),
                                          quality=q), seed=seed + i)
            for i, q in enumerate(qualities)]


def test_trial_aware_compare_resamples_episodes_and_trials(make_run, tmp_path: Path) -> None:
    base = _trials(make_run, "b", [0.7, 0.7, 0.7], 10)
    worse = _trials(make_run, "w", [0.2, 0.25, 0.3], 20)
    result = compare_runs(base, worse, seed=1, n_resamples=2000)
    row = _row(result, "exec_rate")
    assert row.method == "paired-bootstrap+trials" and result.trials == (3, 3)
    assert "over trials (3 baseline, 3 current" in result.note
    assert row.verdict == "regression" and not result.ok
    # the value is the mean over trials of each trial's mean
    per_trial = [np.mean([json.loads(x)["exec_rate"] for x in
                          (r / "records.jsonl").read_text().splitlines()]) for r in worse]
    assert row.current == pytest.approx(np.mean(per_trial), abs=1e-12)
    # the same trials against themselves: every delta 0, verdict same
    same = compare_runs(base, [str(p) for p in base], n_resamples=500)
    assert same.ok and all(r.delta in (0.0, None) and r.verdict in ("same", "n/a")
                           for r in same.rows)
    # trial spread widens the interval compared with one pooled trial of the same episodes
    spread = _trials(make_run, "s", [0.1, 0.9, 0.5], 30)
    wide = _row(compare_runs(base, spread, seed=2, n_resamples=2000), "exec_rate")
    narrow = _row(compare_runs(base[:1], spread[2:], seed=2, n_resamples=2000), "exec_rate")
    assert narrow.method == "paired-bootstrap"
    assert (wide.high - wide.low) > (narrow.high - narrow.low)


def test_trial_globs_on_the_cli(make_run, tmp_path: Path) -> None:
    base = _trials(make_run, "b", [0.7, 0.7], 10)
    cur = _trials(make_run, "c", [0.7, 0.7], 10)
    res = runner.invoke(app, ["compare", "--trials", str(base[0].parent / "b*"),
                              str(cur[0].parent / "c[01]"), "--metric", "exec_rate"])
    assert res.exit_code == 0, res.output
    assert "trials (2 baseline, 2 current" in " ".join(res.output.split())
    assert f"baseline (2 runs read): {base[0]}, {base[1]}" in res.output
    none = runner.invoke(app, ["compare", "--trials", str(tmp_path / "nothing*"), str(cur[0])])
    assert none.exit_code == 2 and "matches no run directory" in none.output
    # without --trials a pattern is a path like any other: there is no run called b*
    literal = runner.invoke(app, ["compare", str(base[0].parent / "b*"), str(cur[0])])
    assert literal.exit_code == 2 and "no such run directory" in literal.output


def test_trials_on_different_episodes_refused(make_run) -> None:
    a = make_run("t0", records=make_records(("env1",), (0,), 5, random.Random(1)))
    b = make_run("t1", records=make_records(("env1",), (0,), 4, random.Random(2)), seed=2)
    with pytest.raises(ConfigError, match="different \\(episode, seed\\) pairs"):
        compare_runs([a, b], a)

"""What a mark means: collapsed configurations, references and baselines (rows and columns),
untrained models and all-zero columns never take bold / orange; the noop floor and the
executable share are shown."""

from __future__ import annotations

import json
from pathlib import Path

from vheval.pipeline.labels import FROM_SCRATCH, UNTRAINED
from vheval.report.collapse import Collapse, is_collapsed, program_diversity
from vheval.report.facts import gather_facts
from vheval.report.frame import load_frame
from vheval.report.layouts import build_tables
from vheval.report.table import Block, Column, Row, Table, highlight, make_cell


def _tables(runs: list[Path]) -> dict[str, Table]:
    frame = load_frame(runs)
    return {t.id: t for t in build_tables(frame, facts=gather_facts(frame)).tables}


def test_collapse_rule() -> None:
    assert is_collapsed(1, 12) and not is_collapsed(2, 12)
    assert is_collapsed(10, 100) and not is_collapsed(11, 100)
    assert not is_collapsed(1, 4)  # too few episodes to call it
    recs = [{"episode_id": f"e{i}", "seed": s, "predicted_program": "[WALK] <a> (1)\n" if s
             else f"[WALK] <a> ({i % 2})"} for i in range(6) for s in (0, 1)]
    assert program_diversity(recs) == (2, 6)  # the most varied seed counts
    assert Collapse(1, 12, 3, 3).label == "collapsed: 1 distinct program over 12 episodes"
    assert Collapse(2, 30, 1, 3).label == (
        "collapsed in 1 of 3 trials: 2 distinct programs over 30 episodes")


def test_collapsed_configuration_is_labelled_named_and_never_marked(make_run) -> None:
    """The collapsed APM scores highest (quality 0.95) yet takes no bold or orange; the label
    and the notes say why; the other learned APM is not marked alone either (one candidate)."""
    runs = [make_run("col", sum="blip", apm="bart=ck/col", regime=FROM_SCRATCH, quality=0.95,
                     seed=1, collapsed=True),
            make_run("ok1", sum="blip", apm="bart=ck/ok1", regime=FROM_SCRATCH, quality=0.5,
                     seed=2),
            make_run("ok2", sum="blip", apm="bart=ck/ok2", regime=FROM_SCRATCH, quality=0.3,
                     seed=3)]
    tables = _tables(runs)
    t2 = tables["table2_apm_sum"]
    col = next(b for b in t2.blocks if "col" in (b.label or ""))
    assert col.rows[0].role == "collapsed"
    assert "collapsed: 1 distinct program over 18 episodes" in col.rows[0].label
    assert not any(c.best or c.top for r in col.rows for c in r.cells)
    notes = " ".join(t2.notes)
    assert "Collapsed configurations, never highlighted" in notes and "bart (col)" in notes
    t1 = tables["table1_env_blocks"]
    block = next(b for b in t1.blocks if "col" in (b.label or ""))
    assert block.mark.startswith("[collapsed") and all(r.role == "collapsed" for r in block.rows)
    assert not any(c.best or c.top for r in block.rows for c in r.cells)
    # the two learned rows still compete for top across blocks in Table 2
    j = [c.key for c in t2.columns].index("exec_rate")
    learned = [b.rows[0].cells[j] for b in t2.blocks if "col" not in (b.label or "")]
    assert sum(c.top for c in learned) >= 1


def test_reference_columns_and_untrained_rows_never_marked(make_run) -> None:
    runs = [make_run(f"r{i}", sum=s, apm=a, objective="reinforce", regime=r, quality=q, seed=i)
            for i, (s, a, r, q) in enumerate([
                ("oracle", "bart=ck/rl", FROM_SCRATCH, 0.9),
                ("oracle", "t5=ck/rl", FROM_SCRATCH, 0.4),
                ("blip", "bart=ck/rl", FROM_SCRATCH, 0.7),
                ("blip", "t5=ck/rl", FROM_SCRATCH, 0.3),
                ("blip", "bert=ck/un", f"{FROM_SCRATCH} SUM, {UNTRAINED} APM", 0.99)])]
    t3 = _tables(runs)["table3_exec_apm_sum"]
    oracle_cols = [j for j, c in enumerate(t3.columns) if c.role == "reference"]
    assert oracle_cols and all(c.group == "oracle" for c in (t3.columns[j] for j in oracle_cols))
    rows = t3.blocks[0].rows
    assert not any(r.cells[j].best for r in rows for j in oracle_cols)
    untrained = next(r for r in rows if r.label.startswith("bert"))
    assert untrained.role == "untrained"
    assert not any(c.best for c in untrained.cells)
    # blip columns: bart (0.7) beats t5 (0.3) among learned rows
    blip = next(j for j, c in enumerate(t3.columns)
                if c.group == "blip" and c.key.endswith("exec_rate"))
    assert next(r for r in rows if r.label.startswith("bart")).cells[blip].best
    # executable share beside the execution rate
    assert [c.label for c in t3.columns[:2]] == ["Execution Rate", "Executable"]


def test_all_zero_column_takes_no_bold() -> None:
    cols = (Column("m", "M"),)
    rows = tuple(Row(f"r{i}", (make_cell([v]),)) for i, v in enumerate((0.0, 0.0, 0.0)))
    (block,) = highlight([Block("b", rows)], cols, top_rows="all")
    assert not any(r.cells[0].best or r.cells[0].top for r in block.rows)
    rows = tuple(Row(f"r{i}", (make_cell([v]),)) for i, v in enumerate((0.0, 0.0002)))
    (block,) = highlight([Block("b", rows)], cols, top_rows="all")
    assert [r.cells[0].best for r in block.rows] == [False, True]


def _noop_records(run: Path) -> list[dict]:
    recs = [json.loads(x) for x in (run / "records.jsonl").read_text().splitlines()]
    return [{**r, "predicted_program": "", "steps": [], "executable": True, "exec_rate": 0.0,
             "success": bool(r["success"]) and r["episode_id"].endswith("ep1"),
             "goal_held_initially": r["episode_id"].endswith("ep1")} for r in recs]


def test_success_tables_show_the_noop_floor(make_run, tmp_path: Path) -> None:
    """The noop baseline row is shown (never marked) and the caption names its success: the
    env-averaged mean of its records, recomputed here from the records."""
    base = make_run("il", sum="blip", apm="bart=ck/il", regime=FROM_SCRATCH, seed=1)
    recs = _noop_records(base)
    noop = make_run("noop", sum="blip", apm="noop", objective="none", regime="n/a",
                    records=recs, seed=2)
    t4 = _tables([base, noop])["table4_success_methods"]
    row = next(r for r in t4.blocks[0].rows if r.label.startswith("noop"))
    assert row.role == "baseline" and "[baseline]" in row.label
    assert not any(c.best for c in row.cells)
    envs = sorted({r["env_id"] for r in recs})
    for split in ("in-distribution", "novel"):
        per_env = []
        for env in envs:
            sub = [r for r in recs if r["env_id"] == env and r["split"] == split]
            by_seed = [sum(bool(r["success"]) for r in sub if r["seed"] == s)
                       / sum(1 for r in sub if r["seed"] == s) for s in (0, 1)]
            per_env.append(by_seed)
        value = sum(sum(s) / 2 for s in per_env) / len(per_env)
        assert f"{100 * value:.2f}% ({split})" in t4.caption
    assert "an empty program succeeds on" in t4.caption
    # without a noop run, the records' goal_held_initially gives the floor instead
    alone = make_run("alone", sum="blip", apm="bart=ck/x", regime=FROM_SCRATCH, records=recs,
                     seed=3)
    t4 = _tables([alone])["table4_success_methods"]
    assert "No noop run here; from the records, an empty program would succeed on" in t4.caption


def test_table_numbers_follow_file_names(make_run) -> None:
    runs = [make_run(f"r{i}", sum=s, apm="bart=ck/apm", objective=o, seed=i)
            for i, (s, o) in enumerate([("oracle", "il"), ("blip", "reinforce")])]
    numbers = {t.id: t.number for t in _tables(runs).values()}
    assert numbers["table1_env_blocks"] == "1"
    assert numbers["table3_exec_apm_sum"] == "3a" and numbers["table3_exec_sum_env"] == "3b"


def test_hyperparameter_table_builds_from_run_manifests_alone(make_run) -> None:
    run = make_run("il", sum="blip", apm="bart=ck/il", regime=FROM_SCRATCH, seed=1)
    manifest = json.loads((run / "manifest.json").read_text())
    manifest["models"] = {"apm": {"name": "bart", "training": {
        "kind": "apm", "arch": "bart", "objective": "il", "regime": FROM_SCRATCH,
        "init": "tiny", "seed": 0, "settings": {"steps": 400, "lr": 0.003,
                                                "imitation.batch_size": 16},
        "n_train": 31, "parameters": 297722}}}
    (run / "manifest.json").write_text(json.dumps(manifest))
    tables = _tables([run])
    hp = tables["table6_hyperparameters"]
    (block,) = hp.blocks
    assert block.label == "APM" and block.rows[0].label == "bart (il)"
    cells = dict(zip([c.key for c in hp.columns], [c.mean_text for c in block.rows[0].cells],
                     strict=True))
    assert cells["steps"] == "400" and cells["batch_size"] == "16"
    assert cells["parameters"] == "297,722" and cells["samples"] == "–"
    assert "400 steps" in " ".join(tables["table1_env_blocks"].notes)


def test_reinforce_sum_and_square_layouts(make_run) -> None:
    through = "SUM trained through bundled:apm-bert-il"
    runs = [make_run("rs", sum="blip=ck/sum-rl", apm="bert=ck/il", objective="reinforce",
                     regime=through, seed=1),
            make_run("a", sum="blip=ck/sum", apm="bart=ck/il", regime=FROM_SCRATCH, seed=2),
            make_run("b", sum="blip=ck/sum", apm="bart=ck/un",
                     regime=f"{FROM_SCRATCH} SUM, {UNTRAINED} APM", seed=3),
            make_run("c", sum="blip=ck/sum-un", apm="bart=ck/il",
                     regime=f"{UNTRAINED} SUM, {FROM_SCRATCH} APM", seed=4),
            make_run("d", sum="blip=ck/sum-un", apm="bart=ck/un", regime=UNTRAINED, seed=5)]
    tables = _tables(runs)
    rs = tables["table3_reinforce_sum_env"]
    assert [r.label for b in rs.blocks for r in b.rows] == ["blip (sum-rl)"]
    assert "bundled:apm-bert-il" in rs.caption
    # the SUM trained through an APM is not an APM trained by REINFORCE
    assert "table3_exec_apm_sum" not in tables
    sq = tables["table5_untrained_vs_trained_2x2"]
    assert [r.label for r in sq.blocks[0].rows] == [f"SUM {UNTRAINED}", f"SUM {FROM_SCRATCH}"]
    assert [c.group for c in sq.columns][::2] == [f"APM {UNTRAINED}",
                                                  f"APM {FROM_SCRATCH} (imitation)"]
    assert all(c.status == "ok" for r in sq.blocks[0].rows for c in r.cells)

"""The table model and its LaTeX / Markdown / CSV renderings.

Expected numbers are worked out by hand in the comments (mean and sample std across trials,
ddof=1, ×100). The hand runs are two trials (``bart=ck/apm/seed-0``, ``seed-1``) of each SUM.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from vheval.pipeline.labels import FINE_TUNED, FROM_SCRATCH, ZERO_SHOT
from vheval.report.frame import load_frame
from vheval.report.layouts import UNTRAINED, build_tables, table1, table2
from vheval.report.render import (
    frame_to_csv,
    md_escape,
    render_latex,
    render_latex_document,
    render_markdown,
    tex_escape,
)
from vheval.report.table import Block, Column, Row, Table, highlight, make_cell

GOLDEN = Path(__file__).parent / "golden"
NASTY = "blip_v2 & co #1 {x} 50% $~^\\"

# (sum, env) -> value of Bleu_1 / exec_rate in trial 0, trial 1
BLEU = {("blip", "env1"): (0.5, 0.7), ("blip", "env2"): (0.3, 0.3),
        (NASTY, "env1"): (0.2, 0.4), (NASTY, "env2"): (0.8, 0.6)}
EXEC = {("blip", "env1"): (1.0, 1.0), ("blip", "env2"): (0.5, 0.0),
        (NASTY, "env1"): (0.5, 0.5), (NASTY, "env2"): (0.5, 0.5)}


def _hand_runs(root: Path) -> list[Path]:
    runs = []
    for i, sum_ in enumerate(("blip", NASTY)):
        for trial in (0, 1):
            rows = []
            for env in ("env1", "env2"):
                base = {"env": env, "seed": 0, "split": "all", "n": 3}
                rows.append({**base, "target": "program", "metric": "Bleu_1",
                             "value": BLEU[(sum_, env)][trial]})
                rows.append({**base, "target": "program", "metric": "SPICE", "value": None})
                rows.append({**base, "target": "execution", "metric": "exec_rate",
                             "value": EXEC[(sum_, env)][trial]})
            run = root / f"run{i}-{trial}"
            run.mkdir()
            (run / "scores.json").write_text(json.dumps({
                "schema_version": 1, "cider_scope": "per-env",
                "config": {"name": run.name, "sum": sum_, "apm": f"bart=ck/apm/seed-{trial}",
                           "objective": "il", "regime": "fine-tuned"},
                "rows": rows}))
            runs.append(run)
    return runs


@pytest.fixture
def hand_table(tmp_path: Path) -> Table:
    result = table1(load_frame(_hand_runs(tmp_path)))
    assert isinstance(result, Table)
    return result


def _cell(table: Table, block: str, row: str, column: str):
    j = [c.key for c in table.columns].index(column)
    b = next(b for b in table.blocks if b.label == block)
    return next(r for r in b.rows if r.label == row).cells[j]


def test_mean_std_across_trials_ddof1_times_100(hand_table: Table) -> None:
    c = _cell(hand_table, "blip", "Environment 1", "Bleu_1")
    assert (c.mean_text, c.std_text, c.n_trials) == ("60.00", "14.14", 2)  # [50, 70]
    c = _cell(hand_table, "blip", "Environment 2", "exec_rate")
    assert (c.mean_text, c.std_text) == ("25.00", "35.36")  # [50, 0]
    # Average: per trial mean over envs (trial0 .4, trial1 .5), then mean ± std
    c = _cell(hand_table, "blip", "Average", "Bleu_1")
    assert (c.mean_text, c.std_text) == ("45.00", "7.07")
    c = _cell(hand_table, "blip", "Average", "exec_rate")
    assert (c.mean_text, c.std_text) == ("62.50", "17.68")  # [75, 50]
    # both trials 50 % exactly: one value, no ±0.00, and the caption says why
    c = _cell(hand_table, NASTY, "Environment 1", "exec_rate")
    assert (c.mean_text, c.std_text, c.identical) == ("50.00", None, True)
    notes = " ".join(hand_table.notes)
    assert "n = 2 trials per configuration" in notes
    assert "identical" in notes and "ddof=1" in notes
    assert "episodes per environment and split: all 3." in notes
    # the caption says what the table shows; the rest is in the notes
    assert "ddof" not in hand_table.caption and "trials" not in hand_table.caption
    # equal only to the printed precision (BLEU of 0 vs 1e-9): still one value, never ±0.00
    near = make_cell([0.0, 1e-11, 2e-11])
    assert (near.mean_text, near.std_text, near.identical) == ("0.00", None, True)
    assert make_cell([0.0, 0.0001]).std_text == "0.01"


def test_unavailable_and_absent_are_na_never_zero(hand_table: Table) -> None:
    assert _cell(hand_table, "blip", "Environment 1", "SPICE").status == "unavailable"
    assert _cell(hand_table, "blip", "Average", "SPICE").status == "unavailable"
    assert _cell(hand_table, "blip", "Environment 1", "CIDEr").status == "absent"
    tex = render_latex(hand_table)
    assert r"n/a\textsuperscript{a}" in tex and r"n/a\textsuperscript{b}" in tex
    assert "SPICE without CoreNLP" in tex and "no run covers this cell" in tex
    assert " 0.00" not in tex


def test_bold_within_block_and_top_across_blocks(hand_table: Table) -> None:
    assert _cell(hand_table, "blip", "Environment 1", "Bleu_1").best
    assert not _cell(hand_table, "blip", "Environment 2", "Bleu_1").best
    assert _cell(hand_table, NASTY, "Environment 2", "Bleu_1").best
    # all rows tie (50.00 both): nothing to single out
    assert not _cell(hand_table, NASTY, "Environment 1", "exec_rate").best
    assert not _cell(hand_table, NASTY, "Environment 2", "exec_rate").best
    # Average rows compete across blocks: 50.00 (nasty) > 45.00 (blip) for BLEU-1
    assert _cell(hand_table, NASTY, "Average", "Bleu_1").top
    assert not _cell(hand_table, "blip", "Average", "Bleu_1").top
    assert _cell(hand_table, "blip", "Average", "exec_rate").top  # 62.50 > 50.00
    tex = render_latex(hand_table)
    # nasty's Average BLEU-1 is 50 in both trials: orange, printed once without ±
    assert r"\textcolor{orange}{\textbf{50.00}}" in tex
    assert r"$\pm$0.00" not in tex
    assert r"\textbf{60.00$\pm$14.14}" in tex


def test_partial_ties_all_marked() -> None:
    cols = (Column("m", "M"),)
    rows = tuple(Row(f"r{i}", (make_cell([v]),)) for i, v in enumerate((0.5, 0.5, 0.4)))
    (block,) = highlight([Block("b", rows)], cols, top_rows="all")
    assert [r.cells[0].best for r in block.rows] == [True, True, False]
    (block,) = highlight([Block("b", rows[:2])], cols, top_rows="all")
    assert not any(r.cells[0].best or r.cells[0].top for r in block.rows)


def test_latex_escapes_every_name(hand_table: Table) -> None:
    tex = render_latex(hand_table)
    escaped = r"blip\_v2 \& co \#1 \{x\} 50\% \$\textasciitilde{}\textasciicircum{}\textbackslash{}"
    assert rf"\multicolumn{{11}}{{l}}{{\textbf{{{escaped}}}}}" in tex
    assert NASTY not in tex
    assert tex_escape("a_b") == r"a\_b"


def test_latex_golden(hand_table: Table) -> None:
    golden = GOLDEN / "table1_hand.tex"
    tex = render_latex(hand_table)
    if os.environ.get("VHEVAL_UPDATE_GOLDEN"):
        golden.write_text(tex)
    assert tex == golden.read_text()


def test_grouped_columns_latex(make_run, tmp_path: Path) -> None:
    runs = [make_run(f"r{i}", sum=s, objective=o, seed=i)
            for i, (s, o) in enumerate([("oracle", "il"), ("oracle", "reinforce"),
                                        ("blip", "il"), ("blip", "reinforce")])]
    tables = {t.id: t for t in build_tables(load_frame(runs)).tables}
    tex = render_latex(tables["table4_success_objectives"])
    assert r"\multicolumn{2}{c}{REINFORCE}" in tex and r"\multicolumn{2}{c}{imitation}" in tex
    assert r"\cmidrule(lr){2-3}" in tex and r"\cmidrule(lr){4-5}" in tex
    golden = GOLDEN / "table4_success_objectives.tex"
    if os.environ.get("VHEVAL_UPDATE_GOLDEN"):
        golden.write_text(tex)
    assert tex == golden.read_text()


def test_success_by_split_matches_records(make_run) -> None:
    """Three trials, two decoding seeds each: a trial's value is its seed mean, ± across trials."""
    runs = [make_run(f"a{t}", apm=f"bart=ck/seed-{t}", seeds=(0, 1), seed=t) for t in range(3)]
    table = build_tables(load_frame(runs))
    t4 = next(t for t in table.tables if t.id == "table4_success_methods")
    for j, split in enumerate(c.key for c in t4.columns):
        per_trial = []
        for run in runs:
            recs = [json.loads(x) for x in (run / "records.jsonl").read_text().splitlines()]
            per_seed = []
            for seed in (0, 1):
                envs = sorted({r["env_id"] for r in recs})
                per_env = []
                for env in envs:
                    rs = [r for r in recs if r["seed"] == seed and r["env_id"] == env
                          and r["split"] == split]
                    per_env.append(sum(bool(r["success"]) for r in rs) / len(rs))
                per_seed.append(100 * sum(per_env) / len(per_env))
            per_trial.append(sum(per_seed) / 2)
        mean = sum(per_trial) / 3
        std = (sum((x - mean) ** 2 for x in per_trial) / 2) ** 0.5
        cell = t4.blocks[0].rows[0].cells[j]
        assert cell.n_trials == 3
        assert cell.mean == pytest.approx(mean, abs=1e-9)
        assert cell.std == pytest.approx(std, abs=1e-9)
    assert "mean over decoding seeds [0, 1]" in " ".join(t4.notes)


def test_layouts_skip_with_reason(make_run) -> None:
    tables = build_tables(load_frame([make_run("a")]))
    skipped = dict(tables.skipped)
    assert "REINFORCE" in skipped["table3_exec_apm_sum"]
    assert {t.id for t in tables.tables} >= {"table1_env_blocks", "table2_apm_sum",
                                             "table4_success_methods"}


def test_table2_blocks_are_apms(make_run) -> None:
    runs = [make_run(f"r{i}", sum=s, apm=a, seed=i) for i, (s, a) in
            enumerate([("oracle", "retrieval"), ("blip", "retrieval"), ("oracle", "bart")])]
    t2 = table2(load_frame(runs))
    assert isinstance(t2, Table)
    assert [b.label for b in t2.blocks] == ["bart", "retrieval"]
    assert [r.label for r in t2.blocks[1].rows] == ["blip [baseline]", "oracle [reference]"]
    assert [r.label for r in t2.blocks[0].rows] == ["oracle [reference]"]


def test_reference_and_baseline_rows_never_best(make_run) -> None:
    """gold / oracle / retrieval rows are context: a learned model's row takes the bold even
    when a reference scores higher."""
    runs = [make_run("gold", sum="blip", apm="gold", quality=0.99, seed=1),
            make_run("retr", sum="blip", apm="retrieval", quality=0.9, seed=2),
            make_run("il", sum="blip", apm="bart=ck/il", quality=0.5, seed=3),
            make_run("rl", sum="blip", apm="bart=ck/rl", quality=0.2, seed=4)]
    t4 = build_tables(load_frame(runs)).tables
    methods = next(t for t in t4 if t.id == "table4_success_methods")
    rows = {r.label: r for r in methods.blocks[0].rows}
    assert rows["gold [reference]"].role == "reference"
    assert rows["retrieval [baseline]"].role == "baseline"
    for label, row in rows.items():
        if row.role:
            assert not any(c.best or c.top for c in row.cells), label
    learned = [rows["bart (il)"], rows["bart (rl)"]]
    for j in range(len(methods.columns)):
        values = [r.cells[j].mean for r in learned]
        if values[0] != values[1]:
            assert learned[values.index(max(values))].cells[j].best
    notes = " ".join(methods.notes)
    assert "[reference]" in notes and "never highlighted" in notes


def test_regime_table_compares_trained_apms_only(make_run) -> None:
    """Table 5 compares APM regimes: gold / retrieval rows (no regime of their own) are left
    out, and a frame with one regime has nothing to compare. With no pretrained weights its
    name and title say untrained vs trained from scratch."""
    scratch = FROM_SCRATCH
    runs = [make_run("gold", sum="blip", apm="gold", regime=f"{scratch} SUM", seed=1),
            make_run("retr", sum="blip", apm="retrieval", regime=f"{scratch} SUM", seed=2),
            make_run("ft", sum="blip", apm="bart=ck/il", regime=scratch, seed=3),
            make_run("un", sum="blip", apm="bart=ck/un",
                     regime=f"{scratch} SUM, {UNTRAINED} APM", seed=4)]
    frame = load_frame(runs)
    t5 = next(t for t in build_tables(frame).tables
              if t.id == "table5_untrained_vs_trained_exec")
    assert t5.title.startswith("Untrained vs trained from scratch")
    # a row per architecture: its untrained and trained checkpoints side by side; columns
    # are the APM's own regime with its objective (the SUM is the column group)
    assert [r.label for r in t5.blocks[0].rows] == ["bart"]
    assert [c.label for c in t5.columns] == [UNTRAINED, f"{scratch} (imitation)"]
    assert {c.group for c in t5.columns} == {"blip"}
    per_env = frame[(frame["metric"] == "exec_rate") & (frame["env"] != "all")
                    & (frame["split"] == "all")]  # each cell: the unweighted mean over envs
    un, ft = (float(per_env.loc[per_env["apm"] == a, "value"].mean())
              for a in ("bart=ck/un", "bart=ck/il"))
    cells = t5.blocks[0].rows[0].cells
    assert (cells[0].mean, cells[1].mean) == pytest.approx((100 * un, 100 * ft))
    notes = " ".join(t5.notes)
    assert "left out" in notes and "No pretrained weights were used" in notes
    assert "bart untrained (random init): bart (un)" in notes
    assert f"bart {scratch} (imitation): bart (il)" in notes
    only_ft = build_tables(load_frame(runs[:3])).skipped
    assert ("table5_regimes_exec", f"one regime only ({scratch}): nothing to compare") in only_ft
    # pretrained weights in play: the vocabulary says zero-shot vs fine-tuned
    pre = [make_run("z", sum="blip", apm="bart=ck/z", regime=ZERO_SHOT, seed=5),
           make_run("f", sum="blip", apm="bart=ck/f", regime=FINE_TUNED, seed=6)]
    ids = {t.id for t in build_tables(load_frame(pre)).tables}
    assert "table5_zero_shot_vs_fine_tuned_exec" in ids


def test_regime_table_keeps_a_row_per_configuration_when_cells_would_mix(make_run) -> None:
    """Two trained imitation checkpoints of one architecture would share a cell: rows stay
    per APM configuration rather than one cell silently averaging two models."""
    runs = [make_run("a", sum="blip", apm="bart=ck/il-a", regime=FROM_SCRATCH, seed=1),
            make_run("b", sum="blip", apm="bart=ck/il-b", regime=FROM_SCRATCH, seed=2),
            make_run("un", sum="blip", apm="bart=ck/un", regime=UNTRAINED, seed=3)]
    t5 = next(t for t in build_tables(load_frame(runs)).tables
              if t.id == "table5_untrained_vs_trained_exec")
    assert [r.label for r in t5.blocks[0].rows] == ["bart (il-a)", "bart (il-b)", "bart (un)"]
    assert [c.label for c in t5.columns] == [UNTRAINED, FROM_SCRATCH]
    assert "more than one configuration per regime and objective" in " ".join(t5.notes)


def test_success_captions_say_what_an_unknown_goal_counts_as(make_run) -> None:
    runs = [make_run("ft", sum="blip", apm="bart=ck/il", regime=FROM_SCRATCH, seed=3),
            make_run("un", sum="blip", apm="bart=ck/un", regime=UNTRAINED, seed=4)]
    tables = {t.id: t for t in build_tables(load_frame(runs)).tables}
    for tid in ("table4_success_methods", "table4_success_objectives",
                "table5_untrained_vs_trained_success"):
        assert "goal is unknown" in " ".join(tables[tid].notes), tid
        assert "an empty program" in tables[tid].caption, tid
    assert "goal is unknown" not in " ".join(tables["table5_untrained_vs_trained_exec"].notes)


def test_markdown_escapes_and_marks(hand_table: Table) -> None:
    md = render_markdown([hand_table])
    assert "| **60.00±14.14** |" in md
    assert "***50.00***" in md and "±0.00" not in md
    assert md_escape("a|b<script>") == "a\\|b&lt;script&gt;"
    assert "<script" not in render_markdown([hand_table], title="<script>x</script>")
    header = next(line for line in md.splitlines() if line.startswith("| SUM"))
    rule = md.splitlines()[md.splitlines().index(header) + 1]
    assert header.count("|") == rule.count("|")


def test_csv_roundtrip(tmp_path: Path) -> None:
    frame = load_frame(_hand_runs(tmp_path))
    back = pd.read_csv(io.StringIO(frame_to_csv(frame)))
    assert len(back) == len(frame)
    assert back["value"].isna().sum() == frame["value"].isna().sum()
    assert set(back["sum"]) == {"blip", NASTY}
    assert set(back["trial"]) == {"apm seed-0", "apm seed-1"}


def _pdflatex_ready() -> str | None:
    if shutil.which("pdflatex") is None:
        return "pdflatex not installed (CI without TeX: golden files cover the LaTeX)"
    for sty in ("booktabs.sty", "multirow.sty", "xcolor.sty"):
        found = subprocess.run(["kpsewhich", sty], capture_output=True, text=True, check=False)
        if not found.stdout.strip():
            return f"{sty} not installed (texlive-latex-extra)"
    return None


@pytest.mark.skipif(_pdflatex_ready() is not None, reason=str(_pdflatex_ready()))
def test_pdflatex_compiles_all_tables(make_run, tmp_path: Path) -> None:
    runs = [make_run(f"r{i}", sum=s, apm="bart=ck/apm", objective=o, regime=r, seed=i)
            for i, (s, o, r) in
            enumerate([("oracle", "il", "fine-tuned"), (NASTY, "reinforce", "zero-shot"),
                       ("oracle", "reinforce", "fine-tuned"), (NASTY, "il", "zero-shot")])]
    tables = build_tables(load_frame(runs)).tables
    assert len(tables) == 8
    doc = tmp_path / "tables.tex"
    doc.write_text(render_latex_document(tables))
    proc = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error",
                           doc.name], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert (tmp_path / "tables.pdf").stat().st_size > 1000

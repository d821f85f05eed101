"""The paper's five table layouts, built from the tidy frame (see docs/design/report.md).

Every builder is a pure function ``frame -> Table | str`` (a reason when the frame lacks the
runs the layout needs). Aggregation: a trial's value is its mean over decoding seeds; an
"Average" (or "averaged over environments") value is, per trial and decoding seed, the
unweighted mean over environments; cells show mean ± std *across trials* (independent training
runs of one configuration; ddof=1), ×100. Reference rows (gold program, oracle summary) and
baselines (retrieval) are marked and never highlighted.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import pandas as pd

from vheval.pipeline.labels import apm_regime
from vheval.report.frame import CONFIG_FIELDS
from vheval.report.table import DDOF, Block, Cell, Column, Row, Table, highlight, make_cell

__all__ = [
    "LAYOUTS",
    "METRIC_LABELS",
    "TEXT_METRICS",
    "TableSet",
    "build_tables",
    "env_label",
    "env_mean",
    "env_sort_key",
    "model_label",
    "objective_label",
]

#: text-metric columns of tables 1 and 2, pycocoevalcap keys in the paper's order
TEXT_METRICS = ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "ROUGE_L", "METEOR", "CIDEr", "SPICE")

METRIC_LABELS = {
    "Bleu_1": "BLEU-1", "Bleu_2": "BLEU-2", "Bleu_3": "BLEU-3", "Bleu_4": "BLEU-4",
    "ROUGE_L": "ROUGE-L", "METEOR": "METEOR", "CIDEr": "CIDEr", "SPICE": "SPICE",
    "exec_rate": "Execution Rate", "success": "Success Rate", "executable": "Executable",
    "gcr": "Goal-Condition Recall",
}

_REINFORCE = {"reinforce", "rl"}
_IMITATION = {"il", "imitation"}
_SPLITS = ("in-distribution", "novel")
_GROUP_KEYS = (*CONFIG_FIELDS, "trial", "split", "seed", "target", "metric")
#: spec names (before ``=``) that make a row context: references bound the task from above,
#: baselines are what a learned model should beat; neither competes for best / top
_REFERENCE_SUMS = {"oracle"}
_REFERENCE_APMS = {"gold"}
_BASELINE_APMS = {"retrieval"}
#: regimes in column order; "untrained (random init)" is a model that never saw an optimiser
#: step, "zero-shot" a pretrained checkpoint used without fine-tuning
UNTRAINED = "untrained (random init)"
#: what every success-rate caption says about its denominator (metrics/execution.py)
SUCCESS_NOTE = ("Every episode counts: one whose goal is unknown (no EAI goal specification and "
                "no final graph to derive one from) counts as not successful, in every row "
                "alike (so even the gold program's row stays below 100 when some goals are "
                "unknown). "
                "Success is judged on the state where execution stopped, as EAI's evaluation "
                "does.")
_REGIME_ORDER = {UNTRAINED: 0, "zero-shot": 1, "fine-tuned": 2}


@dataclass(frozen=True, slots=True)
class TableSet:
    """All tables a frame supports, plus the layouts it could not fill and why."""

    tables: tuple[Table, ...]
    skipped: tuple[tuple[str, str], ...]
    """(table id, reason)."""


def env_label(env: str) -> str:
    """``env3`` -> ``Environment 3``; other ids unchanged."""
    m = re.fullmatch(r"env[_-]?(\d+)", env, flags=re.IGNORECASE)
    return f"Environment {int(m.group(1))}" if m else env


def env_sort_key(env: str) -> tuple[int, str]:
    """Order env ids by their trailing number (``env2`` before ``env10``)."""
    m = re.search(r"(\d+)$", env)
    return (int(m.group(1)) if m else 10**9, env)


def objective_label(objective: str) -> str:
    """``il`` -> ``imitation``, ``reinforce``/``rl`` -> ``REINFORCE``."""
    low = objective.lower()
    if low in _REINFORCE:
        return "REINFORCE"
    if low in _IMITATION:
        return "imitation"
    return objective


def env_mean(frame: pd.DataFrame) -> pd.DataFrame:
    """Per (config, split, seed, target, metric): the unweighted mean over environments.

    Uses per-environment rows; a group that only has an ``env == "all"`` row keeps that row.
    A NaN (unavailable) in any environment makes the mean NaN.
    """
    per_env = frame[frame["env"] != "all"]
    agg = (per_env.assign(_nan=per_env["value"].isna())
           .groupby(list(_GROUP_KEYS), sort=False)
           .agg(value=("value", "mean"), _nan=("_nan", "any")).reset_index())
    agg.loc[agg["_nan"], "value"] = float("nan")
    agg = agg.drop(columns="_nan")
    alls = frame.loc[frame["env"] == "all", list(_GROUP_KEYS) + ["value"]]
    if len(alls):
        have = pd.MultiIndex.from_frame(agg[list(_GROUP_KEYS)]) if len(agg) else None
        keys = pd.MultiIndex.from_frame(alls[list(_GROUP_KEYS)])
        extra = alls if have is None else alls[~keys.isin(have)]
        agg = pd.concat([agg, extra], ignore_index=True)
    return agg


def _seed_cells(frame: pd.DataFrame, keys: Sequence[str],
                decimals: int) -> dict[tuple[str, ...], Cell]:
    """Group by ``keys``; per trial the mean over decoding seeds (NaN if any seed is NaN),
    then one cell of mean ± std across the trials."""
    if frame.empty:
        return {}
    out: dict[tuple[str, ...], Cell] = {}
    for key, group in frame.sort_values(["trial", "seed"]).groupby(list(keys), sort=False):
        k = key if isinstance(key, tuple) else (key,)
        per_trial = [float("nan") if g["value"].isna().any() else float(g["value"].mean())
                     for _, g in group.groupby("trial", sort=True)]
        out[tuple(str(x) for x in k)] = make_cell(per_trial, decimals=decimals)
    return out


def row_role(values: dict[str, str]) -> str | None:
    """``reference`` (gold APM or oracle SUM), ``baseline`` (retrieval APM) or None."""
    names = {f: values[f].partition("=")[0].lower() for f in ("sum", "apm") if f in values}
    if names.get("apm") in _REFERENCE_APMS or names.get("sum") in _REFERENCE_SUMS:
        return "reference"
    if names.get("apm") in _BASELINE_APMS:
        return "baseline"
    return None


def _varying(frame: pd.DataFrame, fields: Sequence[str]) -> list[str]:
    return [f for f in fields if frame[f].nunique() > 1]


def model_label(spec: str) -> str:
    """``bart=checkpoints/apm-bart-il`` -> ``bart (apm-bart-il)``; a bare name unchanged; the
    trials ``bart=ckpt/apm-il/seed-*`` -> ``bart (apm-il)``."""
    name, sep, path = spec.partition("=")
    if not sep:
        return spec
    parts = [p for p in path.replace("\\", "/").split("/") if p]
    if len(parts) > 1 and parts[-1] == "seed-*":
        parts.pop()
    tail = parts[-1] if parts else path
    return f"{name} ({tail})"


def _label(values: dict[str, str], fields: Sequence[str]) -> str:
    parts = []
    for f in fields:
        v = values[f]
        parts.append(objective_label(v) if f == "objective" else
                     model_label(v) if f in ("sum", "apm") else v)
    return " / ".join(parts)


def _row(values: dict[str, str], fields: Sequence[str], cells: Sequence[Cell], *,
         kind: Literal["item", "average"] = "item", label: str | None = None) -> Row:
    """A row labelled by ``fields`` of ``values`` (or ``label``); its role (reference /
    baseline) comes from every config value known for it, marked in the label."""
    role = row_role(values)
    text = _label(values, fields) if label is None else label
    return Row(text + (f" [{role}]" if role and label is None else ""), tuple(cells), kind,
               role)  # type: ignore[arg-type]


def _known(frame: pd.DataFrame, cfg: dict[str, str]) -> dict[str, str]:
    """The config fields of the rows matching ``cfg`` that are the same for all of them (a
    row's role needs its SUM and APM even when the table labels it by other fields)."""
    sub = frame
    for f, v in cfg.items():
        sub = sub[sub[f] == v]
    return {f: str(sub[f].iloc[0]) for f in CONFIG_FIELDS if len(sub) and sub[f].nunique() == 1}


def _configs(frame: pd.DataFrame, fields: Sequence[str]) -> list[dict[str, str]]:
    rows = frame[list(fields)].drop_duplicates().sort_values(list(fields))
    return [dict(zip(fields, map(str, r), strict=True)) for r in rows.itertuples(index=False)]


def _metric_columns() -> list[Column]:
    return [Column(m, METRIC_LABELS[m]) for m in TEXT_METRICS] + [
        Column("exec_rate", METRIC_LABELS["exec_rate"])]


def _select(frame: pd.DataFrame, text_target: str, split: str = "all") -> pd.DataFrame:
    text = (frame["target"] == text_target) & frame["metric"].isin(TEXT_METRICS)
    execution = (frame["target"] == "execution") & (frame["metric"] == "exec_rate")
    return frame[(frame["split"] == split) & (text | execution)]


def _trial_counts(frame: pd.DataFrame) -> str:
    """``n = 3 trials per configuration (1 for: X, Y)``: the most common count, and the
    configurations (by their table label) that have another count."""
    counts = frame.groupby(list(CONFIG_FIELDS), sort=True)["trial"].nunique()
    by_n: dict[int, list[str]] = {}
    for key, n in counts.items():
        values = dict(zip(CONFIG_FIELDS, key, strict=True))
        by_n.setdefault(int(n), []).append(f"{model_label(values['sum'])} + "
                                           f"{model_label(values['apm'])}")
    if list(by_n) == [1]:
        return ("n = 1 trial (one training run) per configuration: no ± is shown (the paper's "
                "± is the std across repeated training runs).")
    common = max(by_n, key=lambda n: (len(by_n[n]), n))
    text = f"n = {common} trial{'s' if common > 1 else ''} per configuration"
    others = [f"{n} for {', '.join(sorted(set(by_n[n])))}"
              for n in sorted(by_n, reverse=True) if n != common]
    return (text + (f" ({'; '.join(others)})" if others else "")
            + ("; one trial: no ±." if 1 in by_n else "."))


def _caption(what: str, frame: pd.DataFrame, averaged: bool, cider: bool = False,
             blocks: Sequence[Block] = ()) -> str:
    seeds = sorted(frame["seed"].unique().tolist())
    parts = [what, (f"Values ×100, mean ± std across trials (independent training runs of a "
                   f"configuration; sample std, ddof={DDOF})."), _trial_counts(frame)]
    if len(seeds) > 1:
        parts.append(f"Each trial's value is its mean over decoding seeds {seeds}.")
    else:
        parts.append(f"Decoding seed {seeds[0]}.")
    identical = sum(c.identical for b in blocks for r in b.rows for c in r.cells)
    if identical:
        parts.append(f"{identical} cell(s) print one value without ±: all their trials gave "
                     "identical values (to the printed precision).")
    per_env = frame.loc[frame["env"] != "all", "n"]
    ns = per_env if len(per_env) else frame["n"]
    lo, hi = int(ns.min()), int(ns.max())
    evals = frame.attrs.get("eval_sets") or []
    where = f" ({', '.join(evals)} episodes)" if evals and evals != ["unknown"] else ""
    parts.append(f"Episodes per environment{where}: {lo if lo == hi else f'{lo}–{hi}'}.")
    if averaged:
        parts.append("Average = unweighted mean over environments, per trial.")
    roles = {r.role for b in blocks for r in b.rows if r.role}
    if roles:
        parts.append("Rows marked [reference] (gold program, oracle summary) or [baseline] "
                     "(retrieval) are context and never highlighted.")
    scope = frame.attrs.get("cider_scope")
    if scope and cider:
        parts.append(f"CIDEr document frequencies: {scope}.")
    return " ".join(parts)


def _cfg_fields(frame: pd.DataFrame) -> list[str]:
    return _varying(frame, CONFIG_FIELDS) or ["sum"]


_FIELD_NAMES = {"sum": "SUM", "apm": "APM", "objective": "objective", "regime": "regime",
                "arch": "APM"}


def _header(fields: Sequence[str]) -> str:
    return " / ".join(_FIELD_NAMES[f] for f in fields)


def table1(frame: pd.DataFrame, *, text_target: str = "program",
           decimals: int = 2) -> Table | str:
    """Per-SUM (per-configuration) blocks, rows Environment 1..N + Average, metric columns."""
    sel = _select(frame, text_target)
    if sel.empty:
        return "no split='all' rows with text or execution metrics"
    fields = _cfg_fields(frame)
    columns = _metric_columns()
    per_env = sel[sel["env"] != "all"]
    envs = sorted(per_env["env"].unique(), key=env_sort_key)
    cells = _seed_cells(per_env, [*fields, "env", "metric"], decimals)
    avg = _seed_cells(env_mean(sel), [*fields, "metric"], decimals)
    blocks = []
    for cfg in _configs(sel, fields):
        base = tuple(cfg[f] for f in fields)
        known = {**_known(sel, cfg), **cfg}
        rows = [_row(known, fields, [cells.get((*base, e, c.key), Cell("absent"))
                                     for c in columns], label=env_label(e)) for e in envs]
        rows.append(_row(known, fields, [avg.get((*base, c.key), Cell("absent"))
                                         for c in columns], kind="average", label="Average"))
        role = row_role(known)
        blocks.append(Block(_label(cfg, fields) + (f" [{role}]" if role else ""), tuple(rows)))
    header = _header(fields)
    blocks = list(highlight(blocks, columns, top_rows="average"))
    return Table(
        "table1_env_blocks", "Per-environment results per SUM" + (
            "" if fields == ["sum"] else " (and the other varying settings)"),
        _caption(f"Text metrics ({text_target} target) and execution rate per environment.",
                 sel, averaged=True, cider=True, blocks=blocks),
        header, "Environment", tuple(columns), tuple(blocks),
        top_legend="best Average across blocks",
    )


def table2(frame: pd.DataFrame, *, text_target: str = "program",
           decimals: int = 2) -> Table | str:
    """APM blocks × SUM rows, metric columns averaged over environments."""
    sel = _select(frame, text_target)
    if sel.empty:
        return "no split='all' rows with text or execution metrics"
    others = _varying(frame, ("objective", "regime"))
    row_fields = ["sum", *others]
    columns = _metric_columns()
    avg = _seed_cells(env_mean(sel), ["apm", *row_fields, "metric"], decimals)
    blocks = []
    for apm in sorted(sel["apm"].unique()):
        sub = sel[sel["apm"] == apm]
        rows = []
        for cfg in _configs(sub, row_fields):
            base = (apm, *(cfg[f] for f in row_fields))
            rows.append(_row({**_known(sub, cfg), **cfg, "apm": apm}, row_fields,
                             [avg.get((*base, c.key), Cell("absent")) for c in columns]))
        blocks.append(Block(model_label(apm), tuple(rows)))
    blocks = list(highlight(blocks, columns, top_rows="all"))
    return Table(
        "table2_apm_sum", "APM × SUM, averaged over environments",
        _caption(f"Text metrics ({text_target} target) and execution rate.", sel,
                 averaged=True, cider=True, blocks=blocks),
        "APM", _header(row_fields), tuple(columns), tuple(blocks),
        top_legend="best in its column across all blocks",
    )


def _exec(frame: pd.DataFrame, metric: str = "exec_rate", split: str = "all") -> pd.DataFrame:
    return frame[(frame["target"] == "execution") & (frame["metric"] == metric)
                 & (frame["split"] == split)]


def _reinforce(frame: pd.DataFrame) -> pd.DataFrame:
    return frame[frame["objective"].str.lower().isin(_REINFORCE)]


def table3_matrix(frame: pd.DataFrame, *, decimals: int = 2) -> Table | str:
    """Execution rate under REINFORCE: APM rows × SUM columns (averaged over environments)."""
    sel = _exec(_reinforce(frame))
    if sel.empty:
        return "no REINFORCE runs (objective 'reinforce') with exec_rate"
    others = _varying(sel, ("regime",))
    row_fields = ["apm", *others]
    sums = sorted(sel["sum"].unique())
    columns = [Column(s, model_label(s), group="SUM") for s in sums]
    avg = _seed_cells(env_mean(sel), [*row_fields, "sum"], decimals)
    rows = [_row(cfg, row_fields,
                 [avg.get((*(cfg[f] for f in row_fields), s), Cell("absent")) for s in sums])
            for cfg in _configs(sel, row_fields)]
    blocks = highlight([Block(None, tuple(rows))], columns, top_rows="none")
    return Table(
        "table3_exec_apm_sum", "Execution rate under REINFORCE, APM × SUM",
        _caption("Execution rate of REINFORCE-trained APMs.", sel, averaged=True,
                 blocks=blocks),
        None, _header(row_fields), tuple(columns), blocks,
    )


def table3_envs(frame: pd.DataFrame, *, decimals: int = 2) -> Table | str:
    """Execution rate under REINFORCE: APM blocks, SUM rows × Environment columns + Average."""
    sel = _exec(_reinforce(frame))
    if sel.empty:
        return "no REINFORCE runs (objective 'reinforce') with exec_rate"
    others = _varying(sel, ("regime",))
    row_fields = ["sum", *others]
    per_env = sel[sel["env"] != "all"]
    envs = sorted(per_env["env"].unique(), key=env_sort_key)
    columns = [Column(e, env_label(e).replace("Environment ", "Env-")) for e in envs]
    columns.append(Column("__average__", "Average", kind="average"))
    cells = _seed_cells(per_env, ["apm", *row_fields, "env"], decimals)
    avg = _seed_cells(env_mean(sel), ["apm", *row_fields], decimals)
    blocks = []
    for apm in sorted(sel["apm"].unique()):
        rows = []
        for cfg in _configs(sel[sel["apm"] == apm], row_fields):
            base = (apm, *(cfg[f] for f in row_fields))
            vals = [cells.get((*base, e), Cell("absent")) for e in envs]
            vals.append(avg.get(base, Cell("absent")))
            rows.append(_row({**cfg, "apm": apm}, row_fields, vals))
        blocks.append(Block(model_label(apm), tuple(rows)))
    blocks = list(highlight(blocks, columns, top_rows="all", top_columns="average"))
    return Table(
        "table3_exec_sum_env", "Execution rate under REINFORCE, SUM × environment",
        _caption("Execution rate of REINFORCE-trained APMs per environment.", sel, averaged=True,
                 blocks=blocks),
        "APM", "SUM", tuple(columns), tuple(blocks),
        top_legend="best Average across blocks",
    )


def _splits(frame: pd.DataFrame) -> pd.DataFrame:
    sel = frame[(frame["target"] == "execution") & (frame["metric"] == "success")
                & frame["split"].isin(_SPLITS)]
    return sel


def table4_methods(frame: pd.DataFrame, *, decimals: int = 2) -> Table | str:
    """Success rate, in-distribution vs novel tasks, one row per method (configuration)."""
    sel = _splits(frame)
    if sel.empty:
        return "no success rows for split 'in-distribution' / 'novel'"
    fields = _cfg_fields(sel)
    splits = [s for s in _SPLITS if s in set(sel["split"])]
    columns = [Column(s, s, group="Success Rate") for s in splits]
    avg = _seed_cells(env_mean(sel), [*fields, "split"], decimals)
    rows = [_row({**_known(sel, cfg), **cfg}, fields,
                 [avg.get((*(cfg[f] for f in fields), s), Cell("absent")) for s in splits])
            for cfg in _configs(sel, fields)]
    blocks = highlight([Block(None, tuple(rows))], columns, top_rows="none")
    return Table(
        "table4_success_methods", "Success rate, in-distribution vs novel tasks",
        _caption(f"Episode success rate per method. {SUCCESS_NOTE}", sel, averaged=True,
                 blocks=blocks),
        None, _header(fields), tuple(columns), blocks,
    )


def table4_objectives(frame: pd.DataFrame, *, decimals: int = 2) -> Table | str:
    """Success rate per SUM/APM configuration × {REINFORCE, imitation} × split."""
    sel = _splits(frame)
    sel = sel[sel["objective"].str.lower().isin(_REINFORCE | _IMITATION)]
    if sel.empty:
        return "no success rows by split for REINFORCE / imitation runs"
    others = _varying(sel, ("regime",))
    row_fields = ["sum", "apm", *others]
    objectives = sorted(sel["objective"].unique(),
                        key=lambda o: (objective_label(o) != "REINFORCE", o))
    splits = [s for s in _SPLITS if s in set(sel["split"])]
    columns = [Column(f"{o}|{s}", s, group=objective_label(o)) for o in objectives for s in splits]
    avg = _seed_cells(env_mean(sel), [*row_fields, "objective", "split"], decimals)
    blocks = highlight([_pivot_block(sel, row_fields, columns, avg)], columns, top_rows="none")
    return Table(
        "table4_success_objectives", "Success rate per configuration, objective and split",
        _caption(f"Episode success rate. {SUCCESS_NOTE}", sel, averaged=True, blocks=blocks),
        None, _header(row_fields), tuple(columns), blocks,
    )


def _pivot_block(sel: pd.DataFrame, row_fields: list[str], columns: list[Column],
                 avg: dict[tuple[str, ...], Cell]) -> Block:
    """One block: a row per configuration of ``row_fields``, a cell per ``field|value`` column
    (``absent`` where no run covers it)."""
    rows = []
    for cfg in _configs(sel, row_fields):
        base = tuple(cfg[f] for f in row_fields)
        rows.append(_row(cfg, row_fields,
                         [avg.get((*base, *c.key.split("|", 1)), Cell("absent"))
                          for c in columns]))
    return Block(None, tuple(rows))


def _apm_is_context(spec: str) -> bool:
    """A reference or baseline APM: it has no training regime of its own."""
    return spec.partition("=")[0].lower() in _REFERENCE_APMS | _BASELINE_APMS


def _regime_column(regime: str, objective: str) -> str:
    """A Table 5 column: the APM's regime, with the training objective when it had one
    (``fine-tuned (imitation)``, ``fine-tuned (REINFORCE)``; ``untrained (random init)``)."""
    if objective in ("", "none") or regime == UNTRAINED:
        return regime
    return f"{regime} ({objective_label(objective)})"


def _table5(frame: pd.DataFrame, metric: str, decimals: int) -> Table | str:
    # regimes compare trained APMs: a gold / retrieval row has no regime of its own (its label
    # would be the SUM's), so it is left out rather than shown under a regime it does not have
    sel = _exec(frame, metric)
    sel = sel[~sel["apm"].map(_apm_is_context)].copy()
    # columns are grouped by SUM already: each column is the APM's own regime
    sel["regime"] = sel["regime"].map(apm_regime)
    regimes = set(sel["regime"])
    if not regimes & {UNTRAINED, "zero-shot", "fine-tuned"}:
        return f"no trained APM with regime '{UNTRAINED}', 'zero-shot' or 'fine-tuned'"
    if len(regimes) < 2:
        return f"one regime only ({min(regimes)}): nothing to compare"
    order = sorted(regimes, key=lambda r: (_REGIME_ORDER.get(r, 3), r))
    sums = sorted(sel["sum"].unique())
    avg_frame = env_mean(sel)
    what = METRIC_LABELS[metric]
    what_note = f"{what}. {SUCCESS_NOTE}" if metric == "success" else f"{what}."
    regime_note = (f"each column is the APM's regime, from its checkpoint's training card: "
                   f"'{UNTRAINED}' is a model no optimiser step touched, 'zero-shot' a "
                   "pretrained checkpoint used without fine-tuning. Reference and baseline "
                   "APMs (gold, retrieval) have no regime and are left out.")
    by_arch = _by_architecture(sel)
    if by_arch is not None:
        # a row per architecture, a column per (regime, objective): one checkpoint
        # configuration per cell, so untrained and fine-tuned sit side by side
        sel, cells = by_arch
        avg_frame = _with_arch_columns(avg_frame)
        row_fields = ["arch"]
        col_order = _column_order(sel)
        columns = [Column(f"{s}|{c}", c, group=model_label(s)) for s in sums for c in col_order]
        avg = _seed_cells(avg_frame, ["arch", "sum", "regime_col"], decimals)
        layout_note = (f"Rows: the APM's architecture; columns grouped by SUM; {regime_note} "
                       f"Each cell is one checkpoint configuration: {cells}.")
    else:
        # two configurations of one architecture share a regime and objective: a row each
        others = _varying(sel, ("objective",))
        row_fields = ["apm", *others]
        columns = [Column(f"{s}|{r}", r, group=model_label(s)) for s in sums for r in order]
        avg = _seed_cells(avg_frame, [*row_fields, "sum", "regime"], decimals)
        layout_note = (f"Rows: the APM configuration (an architecture has more than one "
                       f"configuration per regime and objective here); columns grouped by "
                       f"SUM; {regime_note}")
    blocks = highlight([_pivot_block(sel, row_fields, columns, avg)], columns, top_rows="none")
    first = " / ".join(r for r in order if r != "fine-tuned" and r in _REGIME_ORDER) or "other"
    return Table(
        f"table5_zero_shot_{'exec' if metric == 'exec_rate' else metric}",
        f"{first[0].upper() + first[1:]} vs fine-tuned: {what.lower()}",
        _caption(f"{what_note} {layout_note}", sel, averaged=True, blocks=blocks),
        None, _header(row_fields), tuple(columns), blocks,
    )


#: Table 5 columns of one regime: imitation before REINFORCE (the suffix of the column label)
_OBJECTIVE_ORDER = {" (imitation)": 0, " (REINFORCE)": 1}


def _with_arch_columns(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.assign(arch=frame["apm"].map(lambda spec: spec.partition("=")[0]),
                        regime_col=[_regime_column(r, o) for r, o in
                                    zip(frame["regime"], frame["objective"], strict=True)])


def _by_architecture(sel: pd.DataFrame) -> tuple[pd.DataFrame, str] | None:
    """``sel`` with ``arch`` (the APM's adapter name) and ``regime_col`` columns, and which
    checkpoint each (architecture, column) cell shows; None when some cell would mix two APM
    configurations (then rows stay per configuration)."""
    out = _with_arch_columns(sel)
    if out.groupby(["arch", "sum", "regime_col"])["apm"].nunique().max() > 1:
        return None
    rank = {c: i for i, c in enumerate(_column_order(out))}
    groups = sorted(out.groupby(["arch", "regime_col"], sort=False),
                    key=lambda kv: (kv[0][0], rank[kv[0][1]]))
    cells = "; ".join(
        f"{arch} {col}: {', '.join(sorted(model_label(a) for a in g['apm'].unique()))}"
        for (arch, col), g in groups)
    return out, cells


def _column_order(frame: pd.DataFrame) -> list[str]:
    """Table 5's regime columns in order: untrained, zero-shot, fine-tuned; imitation before
    REINFORCE within a regime."""
    key = {c: (_REGIME_ORDER.get(r, 3), r, _OBJECTIVE_ORDER.get(c[len(r):], 3), c)
           for c, r in zip(frame["regime_col"], frame["regime"], strict=True)}
    return sorted(key, key=key.__getitem__)


def table5_exec(frame: pd.DataFrame, *, decimals: int = 2) -> Table | str:
    """Zero-shot vs fine-tuned APM × SUM, execution rate."""
    return _table5(frame, "exec_rate", decimals)


def table5_success(frame: pd.DataFrame, *, decimals: int = 2) -> Table | str:
    """Zero-shot vs fine-tuned APM × SUM, success rate."""
    return _table5(frame, "success", decimals)


#: every layout in output order: (table id, builder)
LAYOUTS: tuple[tuple[str, Callable[..., Table | str]], ...] = (
    ("table1_env_blocks", table1),
    ("table2_apm_sum", table2),
    ("table3_exec_apm_sum", table3_matrix),
    ("table3_exec_sum_env", table3_envs),
    ("table4_success_methods", table4_methods),
    ("table4_success_objectives", table4_objectives),
    ("table5_zero_shot_exec", table5_exec),
    ("table5_zero_shot_success", table5_success),
)


def build_tables(frame: pd.DataFrame, *, decimals: int = 2) -> TableSet:
    """Every layout the frame can fill; the others listed with the reason."""
    tables: list[Table] = []
    skipped: list[tuple[str, str]] = []
    for table_id, build in LAYOUTS:
        result = build(frame, decimals=decimals)
        if isinstance(result, Table):
            tables.append(result)
        else:
            skipped.append((table_id, result))
    return TableSet(tuple(tables), tuple(skipped))

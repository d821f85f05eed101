"""The paper's five table layouts, built from the tidy frame (see docs/design/report.md).

Every builder is a pure function ``frame -> Table | str`` (a reason when the frame lacks the
runs the layout needs). Aggregation: a trial's value is its mean over decoding seeds; an
"Average" (or "averaged over environments") value is, per trial and decoding seed, the
unweighted mean over environments; cells show mean ± std *across trials* (independent training
runs of one configuration; ddof=1), ×100. Reference rows and columns (gold program, oracle
summary), baselines (retrieval, noop), collapsed configurations (see
:mod:`vheval.report.collapse`) and untrained models are marked and never highlighted.

A caption says what the table shows; everything else a reader needs (benchmark, budget, trials,
seeds, selection, metric definitions, floors and ceilings) goes into the table's ``notes``.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import pandas as pd

from vheval.pipeline.labels import (
    FINE_TUNED,
    FROM_SCRATCH,
    REGIMES,
    UNTRAINED,
    ZERO_SHOT,
    apm_regime,
    sum_regime,
)
from vheval.report.collapse import COLLAPSE_RULE
from vheval.report.facts import ReportFacts
from vheval.report.frame import CONFIG_FIELDS
from vheval.report.table import DDOF, Block, Cell, Column, Row, Table, highlight, make_cell

__all__ = [
    "LAYOUTS",
    "METRIC_LABELS",
    "TEXT_METRICS",
    "UNTRAINED",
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
_BASELINE_APMS = {"retrieval", "noop"}
#: the do-nothing baseline: its success is the floor of every success table
NOOP = "noop"
#: what every success-rate caption says about its denominator (metrics/execution.py)
SUCCESS_NOTE = ("Every episode counts: one whose goal is unknown (no EAI goal specification and "
                "no final graph to derive one from) counts as not successful, in every row "
                "alike (so even the gold program's row stays below 100 when some goals are "
                "unknown). "
                "Success is judged on the state where execution stopped, as EAI's evaluation "
                "does.")
#: regimes in column order (labels.REGIMES): not trained before trained
_REGIME_ORDER = {r: i for i, r in enumerate(REGIMES)}
#: what each regime means, for the notes
REGIME_NOTE = (f"Regimes (from each checkpoint's training card and its init chain): "
               f"'{FROM_SCRATCH}' = random initialisation, then trained; '{FINE_TUNED}' = "
               f"pretrained initialisation, then trained; '{UNTRAINED}' = random weights, no "
               f"optimiser step; '{ZERO_SHOT}' = a pretrained checkpoint used as it is.")
#: metric definitions, for the notes (docs/design/metrics.md)
METRIC_NOTES = {
    "exec_rate": "Execution Rate = mean over episodes of the share of a program's steps the "
                 "interpreter executed before the first failing step.",
    "executable": "Executable = share of episodes whose whole program executed.",
    "success": "Success Rate = share of episodes whose goal holds in the state where "
               "execution stopped.",
    "text": "Text metrics compare the predicted program (or caption) with the reference "
            "(pycocoevalcap: BLEU-n, ROUGE-L, METEOR, CIDEr-D, SPICE), ×100.",
}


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


def row_role(values: dict[str, str], facts: ReportFacts | None = None) -> str | None:
    """``reference`` (gold APM or oracle SUM), ``baseline`` (retrieval / noop APM),
    ``collapsed`` (the configuration emits (nearly) one program), ``untrained`` (an APM no
    optimiser step touched) or None (a learned configuration that competes for marks)."""
    names = {f: values[f].partition("=")[0].lower() for f in ("sum", "apm") if f in values}
    if "apm" not in names and "arch" in values:
        names["apm"] = values["arch"].lower()
    if names.get("apm") in _REFERENCE_APMS or names.get("sum") in _REFERENCE_SUMS:
        return "reference"
    if names.get("apm") in _BASELINE_APMS:
        return "baseline"
    if facts is not None and facts.collapse_of(values) is not None:
        return "collapsed"
    if "regime" in values and apm_regime(values["regime"]).startswith(UNTRAINED):
        return "untrained"
    return None


def _mark(values: dict[str, str], facts: ReportFacts | None) -> str:
    """The label suffix of a context row: `` [reference]``, `` [collapsed: ...]``."""
    role = row_role(values, facts)
    if role == "collapsed" and facts is not None:
        collapse = facts.collapse_of(values)
        return f" [{collapse.label}]" if collapse else ""
    return f" [{role}]" if role in ("reference", "baseline") else ""


def _row(values: dict[str, str], fields: Sequence[str], cells: Sequence[Cell],
         facts: ReportFacts | None, *, kind: Literal["item", "average"] = "item",
         label: str | None = None, pool: pd.DataFrame | None = None) -> Row:
    """A row labelled by ``fields`` of ``values`` (or ``label``); its role comes from every
    config value known for it, marked in the label. ``pool``: the frame rows a row pools
    from several configurations (a row per architecture): it is collapsed when any is."""
    role = row_role(values, facts)
    text = _label(values, fields) + _mark(values, facts) if label is None else label
    if role is None and pool is not None and facts is not None:
        flagged = []
        for cfg in _configs(pool, CONFIG_FIELDS):
            collapse = facts.collapse_of(cfg)
            if collapse is not None:
                flagged.append(f"{model_label(cfg['apm'])} {objective_label(cfg['objective'])}"
                               f" {collapse.label}")
        if flagged:
            role = "collapsed"
            text += f" [{'; '.join(flagged)}]" if label is None else ""
    return Row(text, tuple(cells), kind, role)  # type: ignore[arg-type]


def _column_role(spec: str) -> Literal["reference", "baseline"] | None:
    """A SUM / APM column that is a reference or baseline (the oracle SUM column)."""
    name = spec.partition("=")[0].lower()
    if name in _REFERENCE_SUMS | _REFERENCE_APMS:
        return "reference"
    return "baseline" if name in _BASELINE_APMS else None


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


def _cfg_fields(frame: pd.DataFrame) -> list[str]:
    return _varying(frame, CONFIG_FIELDS) or ["sum"]


_FIELD_NAMES = {"sum": "SUM", "apm": "APM", "objective": "objective", "regime": "regime",
                "arch": "APM"}


def _header(fields: Sequence[str]) -> str:
    return " / ".join(_FIELD_NAMES[f] for f in fields)


def _metric_columns() -> list[Column]:
    return [Column(m, METRIC_LABELS[m]) for m in TEXT_METRICS] + [
        Column("exec_rate", METRIC_LABELS["exec_rate"]),
        Column("executable", METRIC_LABELS["executable"])]


def _select(frame: pd.DataFrame, text_target: str, split: str = "all") -> pd.DataFrame:
    text = (frame["target"] == text_target) & frame["metric"].isin(TEXT_METRICS)
    execution = (frame["target"] == "execution") & frame["metric"].isin(
        ("exec_rate", "executable"))
    return frame[(frame["split"] == split) & (text | execution)]


def _pct(value: float) -> str:
    return f"{100 * value:.2f}%"


def _split_mean(frame: pd.DataFrame, apm: str, metric: str = "success") -> dict[str, float]:
    """Split -> env-averaged ``metric`` of the runs whose APM adapter is ``apm`` (mean over
    their trials and seeds), for the floor / ceiling notes."""
    sel = frame[(frame["apm"].map(lambda a: a.partition("=")[0].lower()) == apm)
                & (frame["target"] == "execution") & (frame["metric"] == metric)]
    if sel.empty:
        return {}
    avg = env_mean(sel)
    return {str(k): float(v) for k, v in avg.groupby("split")["value"].mean().items()}


def success_floor(frame: pd.DataFrame, facts: ReportFacts | None) -> str:
    """The caption sentence naming the do-nothing floor."""
    floor = _split_mean(frame, NOOP)
    splits = [s for s in (*_SPLITS, "all") if s in floor]
    if splits:
        parts = ", ".join(f"{_pct(floor[s])} ({s})" for s in splits)
        return (f"The {NOOP} baseline row is the floor: an empty program succeeds on {parts} "
                f"of these episodes (goals that already hold initially).")
    goals = facts.goals if facts is not None else {}
    held = [(s, g) for s in (*_SPLITS, "all") if (g := goals.get(s)) and
            g.held_initially is not None]
    if held:
        parts = ", ".join(f"{_pct(g.held_initially / g.episodes)} ({s})"  # type: ignore[operator]
                          for s, g in held)
        return (f"No {NOOP} run here; from the records, an empty program would succeed on "
                f"{parts} of these episodes (goal held initially; pooled, not env-averaged).")
    return (f"No {NOOP} baseline run and no goal_held_initially in the records: the floor an "
            "empty program reaches is not shown.")


def _ceiling(frame: pd.DataFrame, facts: ReportFacts | None) -> str | None:
    gold = _split_mean(frame, "gold")
    splits = [s for s in (*_SPLITS, "all") if s in gold]
    if not splits:
        return None
    text = "Success ceiling: the gold program succeeds on " + ", ".join(
        f"{_pct(gold[s])} ({s})" for s in splits) + "."
    goals = facts.goals if facts is not None else {}
    why = [f"{g.unknown} of {g.episodes} {s} episodes" for s in splits
           if (g := goals.get(s)) and g.unknown]
    if why:
        text += (" It is below 100 because episodes whose goal is unknown count as failures "
                 f"({'; '.join(why)} have no known goal), and execution can stop early.")
    return text


def _training_note(facts: ReportFacts | None) -> str | None:
    if facts is None or not facts.trained:
        return None
    parts = []
    for t in facts.trained:
        s = t.summary
        settings = s.get("settings") or {}
        size = f"{s['parameters']:,} parameters" if s.get("parameters") else "size unknown"
        budget = (f"{settings['steps']} steps" if "steps" in settings else "no training steps")
        parts.append(f"{t.role.upper()} {model_label(t.spec)}: {s.get('arch')}, {size}, "
                     f"{s.get('regime')}, objective {s.get('objective')}, {budget}"
                     + (f", {s['n_train']} training episodes" if s.get("n_train") else ""))
    return "Models and training budget (from the training cards in the run manifests): " + (
        "; ".join(sorted(set(parts)))) + "."


def _notes(frame: pd.DataFrame, facts: ReportFacts | None, blocks: Sequence[Block], *,
           metrics: Sequence[str], averaged: bool, cider: bool = False,
           extra: Sequence[str] = ()) -> tuple[str, ...]:
    """The notes block under a table: everything a reader needs besides what it shows."""
    seeds = sorted(frame["seed"].unique().tolist())
    bench = frame.attrs.get("benchmark") or "unknown"
    evals = [e for e in (frame.attrs.get("eval_sets") or []) if e != "unknown"]
    per_env = frame[frame["env"] != "all"]
    ns = per_env if len(per_env) else frame
    counts = []
    for split in ("all", *_SPLITS):
        sub = ns.loc[ns["split"] == split, "n"]
        if len(sub):
            lo, hi = int(sub.min()), int(sub.max())
            counts.append(f"{split} {lo if lo == hi else f'{lo}–{hi}'}")
    envs = sorted(per_env["env"].unique(), key=env_sort_key)
    notes = [f"Benchmark: {bench}" + (f" ({', '.join(evals)} episodes)" if evals else "")
             + f"; {len(envs)} environments; episodes per environment and split: "
             + ", ".join(counts) + "."]
    training = _training_note(facts)
    if training:
        notes.append(training)
    notes.append(f"Values ×100, mean ± std across trials (independent training runs of a "
                 f"configuration; sample std, ddof={DDOF}). " + _trial_counts(frame))
    notes.append(f"Each trial's value is its mean over decoding seeds {seeds}." if len(seeds) > 1
                 else f"Decoding seed {seeds[0]} (greedy decoding: one seed per trial).")
    notes.append("Selection: training settings were chosen on the validation partition only, "
                 "never on these evaluation episodes; each configuration is evaluated with the "
                 "checkpoint its training run wrote.")
    if facts is not None and facts.grammar:
        notes.append(f"The APM reads the task title and description (and the SUM's summary) and "
                     f"decodes under {facts.grammar}, so SUMs of different quality can give "
                     f"similar execution.")
    identical = sum(c.identical for b in blocks for r in b.rows for c in r.cells)
    if identical:
        notes.append(f"{identical} cell(s) print one value without ±: all their trials gave "
                     "identical values (to the printed precision).")
    if averaged:
        text = "Average = unweighted mean over environments, per trial."
        novel = sorted(frame.loc[(frame["split"] == "novel") & (frame["env"] != "all"),
                                 "env"].unique())
        if "novel" in set(frame["split"]) and len(novel) < len(envs):
            text += (f" The novel split's Average covers only the {len(novel)} environments "
                     f"with novel episodes ({', '.join(sorted(novel, key=env_sort_key))}).")
        notes.append(text)
    for m in metrics:
        if m in METRIC_NOTES:
            notes.append(METRIC_NOTES[m])
    if "success" in metrics:
        notes.append(SUCCESS_NOTE)
        ceiling = _ceiling(frame, facts)
        if ceiling:
            notes.append(ceiling)
    scope = frame.attrs.get("cider_scope")
    if cider:
        notes.append(f"CIDEr document frequencies (IDF scope): {scope}." if scope else
                     "CIDEr IDF scope: not recorded by these runs.")
    roles = {r.role for b in blocks for r in b.rows if r.role}
    if roles & {"reference", "baseline"}:
        notes.append("Rows marked [reference] (gold program, oracle summary) or [baseline] "
                     "(retrieval, noop = empty program) are context and never highlighted.")
    if "untrained" in roles:
        notes.append(f"Untrained APMs ({UNTRAINED}) are shown but never highlighted: nothing "
                     "was learned to compare.")
    if facts is not None:
        flagged = sorted(
            f"{model_label(cfg['sum'])} + {model_label(cfg['apm'])} "
            f"({objective_label(cfg['objective'])}, {cfg['regime']}): {collapse.label}"
            for cfg in _configs(frame, CONFIG_FIELDS)
            if (collapse := facts.collapse_of(cfg)) is not None
            and row_role(cfg) not in ("reference", "baseline"))
        if flagged:
            notes.append(f"Collapsed configurations, never highlighted ({COLLAPSE_RULE}): "
                         + "; ".join(flagged) + ".")
        if facts.unchecked_runs:
            notes.append(f"{facts.unchecked_runs} run(s) have no records.jsonl: not checked "
                         "for collapse.")
    notes.extend(extra)
    return tuple(notes)




def table1(frame: pd.DataFrame, *, text_target: str = "program", decimals: int = 2,
           facts: ReportFacts | None = None) -> Table | str:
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
                                     for c in columns], facts, label=env_label(e))
                for e in envs]
        rows.append(_row(known, fields, [avg.get((*base, c.key), Cell("absent"))
                                         for c in columns], facts, kind="average",
                         label="Average"))
        blocks.append(Block(_label(cfg, fields), tuple(rows), _mark(known, facts).strip()))
    header = _header(fields)
    blocks = list(highlight(blocks, columns, top_rows="average"))
    return Table(
        "table1_env_blocks", "Per-environment results per SUM" + (
            "" if fields == ["sum"] else " (and the other varying settings)"),
        f"Text metrics ({text_target} target), execution rate and executable share per "
        "environment.",
        header, "Environment", tuple(columns), tuple(blocks),
        top_legend="best Average across blocks",
        notes=_notes(sel, facts, blocks, metrics=("text", "exec_rate", "executable"),
                     averaged=True, cider=True),
    )


def table2(frame: pd.DataFrame, *, text_target: str = "program", decimals: int = 2,
           facts: ReportFacts | None = None) -> Table | str:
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
                             [avg.get((*base, c.key), Cell("absent")) for c in columns],
                             facts))
        blocks.append(Block(model_label(apm), tuple(rows)))
    blocks = list(highlight(blocks, columns, top_rows="all"))
    return Table(
        "table2_apm_sum", "APM × SUM, averaged over environments",
        f"Text metrics ({text_target} target), execution rate and executable share, averaged "
        "over environments.",
        "APM", _header(row_fields), tuple(columns), tuple(blocks),
        top_legend="best in its column across all blocks",
        notes=_notes(sel, facts, blocks, metrics=("text", "exec_rate", "executable"),
                     averaged=True, cider=True),
    )


def _exec(frame: pd.DataFrame, metric: str | Sequence[str] = "exec_rate",
          split: str = "all") -> pd.DataFrame:
    metrics = (metric,) if isinstance(metric, str) else tuple(metric)
    return frame[(frame["target"] == "execution") & frame["metric"].isin(metrics)
                 & (frame["split"] == split)]


def _through(frame: pd.DataFrame) -> pd.Series:
    """Rows of runs whose SUM was trained through a frozen APM (their objective is the SUM's)."""
    return frame["regime"].str.startswith("SUM trained through")


def _reinforce(frame: pd.DataFrame) -> pd.DataFrame:
    """Runs of REINFORCE-trained APMs (not SUMs trained by REINFORCE through an APM)."""
    return frame[frame["objective"].str.lower().isin(_REINFORCE) & ~_through(frame)]


def table3_matrix(frame: pd.DataFrame, *, decimals: int = 2,
                  facts: ReportFacts | None = None) -> Table | str:
    """Execution rate and executable share under REINFORCE: APM rows × SUM column pairs
    (averaged over environments)."""
    sel = _exec(_reinforce(frame), ("exec_rate", "executable"))
    if sel.empty:
        return "no REINFORCE runs (objective 'reinforce') with exec_rate"
    others = _varying(sel, ("regime",))
    row_fields = ["apm", *others]
    sums = sorted(sel["sum"].unique())
    columns = [Column(f"{s}|{m}", METRIC_LABELS[m], group=model_label(s), role=_column_role(s))
               for s in sums for m in ("exec_rate", "executable")]
    avg = _seed_cells(env_mean(sel), [*row_fields, "sum", "metric"], decimals)
    rows = []
    for cfg in _configs(sel, row_fields):
        base = tuple(cfg[f] for f in row_fields)
        vals = [avg.get((*base, *c.key.split("|", 1)), Cell("absent")) for c in columns]
        rows.append(_row({**_known(sel, cfg), **cfg}, row_fields, vals, facts))
    blocks = highlight([Block(None, tuple(rows))], columns, top_rows="none")
    return Table(
        "table3_exec_apm_sum", "Execution under REINFORCE, APM × SUM",
        "Execution rate and executable share of REINFORCE-trained APMs (columns grouped by "
        "SUM), averaged over environments.",
        None, _header(row_fields), tuple(columns), blocks,
        notes=_notes(sel, facts, blocks, metrics=("exec_rate", "executable"), averaged=True,
                     extra=(("A column under the oracle SUM (a reference) is never "
                            "highlighted."),) if any(c.role for c in columns) else ()),
    )


def _env_table(sel: pd.DataFrame, block_field: str, row_fields: list[str], decimals: int,
               facts: ReportFacts | None) -> tuple[list[Column], list[Block]]:
    """Blocks by ``block_field``, rows by ``row_fields``; Environment columns + Average
    execution rate + Average executable share."""
    rate = sel[sel["metric"] == "exec_rate"]
    per_env = rate[rate["env"] != "all"]
    envs = sorted(per_env["env"].unique(), key=env_sort_key)
    columns = [Column(e, env_label(e).replace("Environment ", "Env-")) for e in envs]
    columns.append(Column("__average__", "Average", kind="average"))
    columns.append(Column("__executable__", "Executable (Avg.)", kind="average"))
    cells = _seed_cells(per_env, [block_field, *row_fields, "env"], decimals)
    avg = _seed_cells(env_mean(sel), [block_field, *row_fields, "metric"], decimals)
    blocks = []
    for head in sorted(sel[block_field].unique()):
        sub = sel[sel[block_field] == head]
        rows = []
        for cfg in _configs(sub, row_fields):
            base = (head, *(cfg[f] for f in row_fields))
            vals = [cells.get((*base, e), Cell("absent")) for e in envs]
            vals.append(avg.get((*base, "exec_rate"), Cell("absent")))
            vals.append(avg.get((*base, "executable"), Cell("absent")))
            rows.append(_row({**_known(sub, cfg), **cfg, block_field: head}, row_fields, vals,
                             facts))
        blocks.append(Block(model_label(head), tuple(rows)))
    return columns, list(highlight(blocks, columns, top_rows="all", top_columns="average"))


def table3_envs(frame: pd.DataFrame, *, decimals: int = 2,
                facts: ReportFacts | None = None) -> Table | str:
    """Execution rate under REINFORCE: APM blocks, SUM rows × Environment columns + Average."""
    sel = _exec(_reinforce(frame), ("exec_rate", "executable"))
    if sel.empty:
        return "no REINFORCE runs (objective 'reinforce') with exec_rate"
    others = _varying(sel, ("regime",))
    columns, blocks = _env_table(sel, "apm", ["sum", *others], decimals, facts)
    return Table(
        "table3_exec_sum_env", "Execution rate under REINFORCE, SUM × environment",
        "Execution rate of REINFORCE-trained APMs per environment, with the averaged "
        "executable share.",
        "APM", "SUM", tuple(columns), tuple(blocks),
        top_legend="best Average across blocks",
        notes=_notes(sel, facts, blocks, metrics=("exec_rate", "executable"), averaged=True),
    )


def table3_reinforce_sum(frame: pd.DataFrame, *, decimals: int = 2,
                         facts: ReportFacts | None = None) -> Table | str:
    """The paper's REINFORCE-SUM table: SUMs trained by REINFORCE through a frozen APM
    (BERT in the paper), execution rate per environment."""
    sel = _exec(frame[_through(frame) & frame["objective"].str.lower().isin(_REINFORCE)],
                ("exec_rate", "executable"))
    if sel.empty:
        return ("no SUM trained by REINFORCE through a frozen APM (`vheval train sum "
                "--objective reinforce --apm ...`) in these runs")
    columns, blocks = _env_table(sel, "apm", ["sum"], decimals, facts)
    through = sorted({r.removeprefix("SUM trained through ").partition(",")[0]
                      for r in sel["regime"].unique()})
    return Table(
        "table3_reinforce_sum_env", "Execution rate of SUMs trained by REINFORCE",
        "Execution rate per environment of SUMs trained by REINFORCE through a frozen APM "
        f"({', '.join(through)}), with the averaged executable share.",
        "APM", "SUM", tuple(columns), tuple(blocks),
        top_legend="best Average across blocks",
        notes=_notes(sel, facts, blocks, metrics=("exec_rate", "executable"), averaged=True,
                     extra=(("The APM is frozen: only the SUM was trained, with the APM's "
                            "execution reward."),)),
    )


def _splits(frame: pd.DataFrame) -> pd.DataFrame:
    sel = frame[(frame["target"] == "execution") & (frame["metric"] == "success")
                & frame["split"].isin(_SPLITS)]
    return sel


def table4_methods(frame: pd.DataFrame, *, decimals: int = 2,
                   facts: ReportFacts | None = None) -> Table | str:
    """Success rate, in-distribution vs novel tasks, one row per method (configuration)."""
    sel = _splits(frame)
    if sel.empty:
        return "no success rows for split 'in-distribution' / 'novel'"
    fields = _cfg_fields(sel)
    splits = [s for s in _SPLITS if s in set(sel["split"])]
    columns = [Column(s, s, group="Success Rate") for s in splits]
    avg = _seed_cells(env_mean(sel), [*fields, "split"], decimals)
    rows = [_row({**_known(sel, cfg), **cfg}, fields,
                 [avg.get((*(cfg[f] for f in fields), s), Cell("absent")) for s in splits],
                 facts)
            for cfg in _configs(sel, fields)]
    blocks = highlight([Block(None, tuple(rows))], columns, top_rows="none")
    return Table(
        "table4_success_methods", "Success rate, in-distribution vs novel tasks",
        f"Episode success rate per method. {success_floor(sel, facts)}",
        None, _header(fields), tuple(columns), blocks,
        notes=_notes(sel, facts, blocks, metrics=("success",), averaged=True),
    )


def _arch(spec: str) -> str:
    return spec.partition("=")[0]


def table4_objectives(frame: pd.DataFrame, *, decimals: int = 2,
                      facts: ReportFacts | None = None) -> Table | str:
    """The appendix success table: a row per SUM × APM architecture, columns objective ×
    split (each cell that architecture's checkpoint trained with that objective); rows stay
    per APM configuration when a cell would mix two checkpoints."""
    sel = _splits(frame)
    sel = sel[sel["objective"].str.lower().isin(_REINFORCE | _IMITATION) & ~_through(sel)]
    if sel.empty:
        return "no success rows by split for REINFORCE / imitation runs"
    sel = sel.assign(arch=sel["apm"].map(_arch))
    by_arch = sel.groupby(["sum", "arch", "objective"])["apm"].nunique().max() == 1
    others = _varying(sel, ("regime",)) if not by_arch else []
    row_fields = ["sum", "arch" if by_arch else "apm", *others]
    objectives = sorted(sel["objective"].unique(),
                        key=lambda o: (objective_label(o) != "REINFORCE", o))
    splits = [s for s in _SPLITS if s in set(sel["split"])]
    columns = [Column(f"{o}|{s}", s, group=objective_label(o)) for o in objectives for s in splits]
    avg = _seed_cells(env_mean(sel.drop(columns="arch")).assign(
        arch=lambda f: f["apm"].map(_arch)), [*row_fields, "objective", "split"], decimals)
    rows = []
    for cfg in _configs(sel, row_fields):
        base = tuple(cfg[f] for f in row_fields)
        vals = [avg.get((*base, *c.key.split("|", 1)), Cell("absent")) for c in columns]
        rows.append(_row({**_known(sel, cfg), **cfg}, row_fields, vals, facts,
                         pool=_matching(sel, cfg)))
    blocks = highlight([Block(None, tuple(rows))], columns, top_rows="none")
    cells = "; ".join(
        f"{a} {objective_label(o)}: {', '.join(sorted(model_label(x) for x in g.unique()))}"
        for (a, o), g in sel.groupby(["arch", "objective"])["apm"]) if by_arch else ""
    return Table(
        "table4_success_objectives", "Success rate per SUM × APM, objective and split",
        f"Episode success rate of every SUM × APM pair, by training objective and split. "
        f"{success_floor(frame, facts)}",
        None, _header(row_fields).replace("arch", "APM"), tuple(columns), blocks,
        notes=_notes(sel.drop(columns="arch"), facts, blocks, metrics=("success",),
                     averaged=True, extra=(f"Checkpoint per cell: {cells}.",) if cells else ()),
    )


def _apm_is_context(spec: str) -> bool:
    """A reference or baseline APM: it has no training regime of its own."""
    return spec.partition("=")[0].lower() in _REFERENCE_APMS | _BASELINE_APMS


def _regime_column(regime: str, objective: str) -> str:
    """A Table 5 column: the APM's regime, with the training objective when it had one
    (``trained from scratch (imitation)``; ``untrained (random init)``)."""
    if objective in ("", "none") or regime in (UNTRAINED, ZERO_SHOT):
        return regime
    return f"{regime} ({objective_label(objective)})"


def _regime_names(regimes: set[str]) -> tuple[str, str, str]:
    """(id stem, title, note) of a regime comparison, in the vocabulary of labels.py."""
    if regimes & {ZERO_SHOT, FINE_TUNED}:
        return ("zero_shot_vs_fine_tuned", "Zero-shot vs fine-tuned",
                ("Pretrained weights were used: zero-shot = pretrained, not trained; "
                "fine-tuned = pretrained, then trained."))
    return ("untrained_vs_trained", "Untrained vs trained from scratch",
            ("No pretrained weights were used (none are reachable offline): the untrained "
            "models are random initialisations, and the trained ones started from random "
            "weights too. This compares untrained with trained, not the paper's zero-shot "
            "(pretrained) with fine-tuned."))


def _table5(frame: pd.DataFrame, metric: str, decimals: int,
            facts: ReportFacts | None) -> Table | str:
    # regimes compare trained APMs: a gold / retrieval row has no regime of its own (its label
    # would be the SUM's), so it is left out rather than shown under a regime it does not have
    sel = _exec(frame, metric)
    sel = sel[~sel["apm"].map(_apm_is_context) & ~_through(sel)].copy()
    # columns are grouped by SUM already: each column is the APM's own regime
    sel["regime"] = sel["regime"].map(apm_regime)
    regimes = set(sel["regime"])
    if not regimes & set(REGIMES):
        return f"no trained APM with a regime of {', '.join(REGIMES)}"
    if len(regimes) < 2:
        return f"one regime only ({min(regimes)}): nothing to compare"
    stem, title, vocab_note = _regime_names(regimes)
    sums = sorted(sel["sum"].unique())
    avg_frame = env_mean(sel)
    what = METRIC_LABELS[metric]
    regime_note = ("each column is the APM's regime (and objective), from its checkpoint's "
                   "training card. Reference and baseline APMs (gold, retrieval, noop) have "
                   "no regime and are left out.")
    by_arch = _by_architecture(sel)
    if by_arch is not None:
        # a row per architecture, a column per (regime, objective): one checkpoint
        # configuration per cell, so untrained and trained sit side by side
        sel, cells = by_arch
        avg_frame = _with_arch_columns(avg_frame)
        row_fields = ["arch"]
        col_order = _column_order(sel)
        columns = [Column(f"{s}|{c}", c, group=model_label(s), role=_column_role(s))
                   for s in sums for c in col_order]
        avg = _seed_cells(avg_frame, ["arch", "sum", "regime_col"], decimals)
        layout_note = (f"Rows: the APM's architecture; columns grouped by SUM; {regime_note} "
                       f"Each cell is one checkpoint configuration: {cells}.")
    else:
        # two configurations of one architecture share a regime and objective: a row each
        others = _varying(sel, ("objective",))
        row_fields = ["apm", *others]
        order = sorted(regimes, key=lambda r: (_REGIME_ORDER.get(r, 9), r))
        columns = [Column(f"{s}|{r}", r, group=model_label(s), role=_column_role(s))
                   for s in sums for r in order]
        avg = _seed_cells(avg_frame, [*row_fields, "sum", "regime"], decimals)
        layout_note = (f"Rows: the APM configuration (an architecture has more than one "
                       f"configuration per regime and objective here); columns grouped by "
                       f"SUM; {regime_note}")
    block = _pivot_block(sel, row_fields, columns, avg, facts)
    blocks = highlight([block], columns, top_rows="none")
    caption = f"{what} by APM regime, averaged over environments."
    if metric == "success":
        caption += " " + success_floor(frame, facts)
    extra = [vocab_note, layout_note, REGIME_NOTE]
    if any(c.role for c in columns):
        extra.append("Columns under the oracle SUM (a reference) are never highlighted.")
    return Table(
        f"table5_{stem}_{'exec' if metric == 'exec_rate' else metric}",
        f"{title}: {what.lower()}", caption,
        None, _header(row_fields), tuple(columns), blocks,
        notes=_notes(sel, facts, blocks, metrics=(metric,), averaged=True, extra=extra),
    )


def _pivot_block(sel: pd.DataFrame, row_fields: list[str], columns: list[Column],
                 avg: dict[tuple[str, ...], Cell], facts: ReportFacts | None) -> Block:
    """One block: a row per configuration of ``row_fields``, a cell per ``field|value`` column
    (``absent`` where no run covers it)."""
    rows = []
    for cfg in _configs(sel, row_fields):
        base = tuple(cfg[f] for f in row_fields)
        rows.append(_row({**_known(sel, cfg), **cfg}, row_fields,
                         [avg.get((*base, *c.key.split("|", 1)), Cell("absent"))
                          for c in columns], facts, pool=_matching(sel, cfg)))
    return Block(None, tuple(rows))


def _matching(frame: pd.DataFrame, cfg: dict[str, str]) -> pd.DataFrame:
    sub = frame
    for f, v in cfg.items():
        sub = sub[sub[f] == v]
    return sub


#: Table 5 columns of one regime: imitation before REINFORCE (the suffix of the column label)
_OBJECTIVE_ORDER = {" (imitation)": 0, " (REINFORCE)": 1}


def _with_arch_columns(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.assign(arch=frame["apm"].map(_arch),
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
    """Table 5's regime columns in order (labels.REGIMES); imitation before REINFORCE within
    a regime."""
    key = {c: (_REGIME_ORDER.get(r, 9), r, _OBJECTIVE_ORDER.get(c[len(r):], 3), c)
           for c, r in zip(frame["regime_col"], frame["regime"], strict=True)}
    return sorted(key, key=key.__getitem__)


def table5_exec(frame: pd.DataFrame, *, decimals: int = 2,
                facts: ReportFacts | None = None) -> Table | str:
    """APM regimes (untrained / zero-shot vs trained) × SUM, execution rate."""
    return _table5(frame, "exec_rate", decimals, facts)


def table5_success(frame: pd.DataFrame, *, decimals: int = 2,
                   facts: ReportFacts | None = None) -> Table | str:
    """APM regimes × SUM, success rate."""
    return _table5(frame, "success", decimals, facts)


def table5_square(frame: pd.DataFrame, *, decimals: int = 2,
                  facts: ReportFacts | None = None) -> Table | str:
    """The paper's 2×2: SUM regime rows × APM regime columns (execution rate and success),
    one block per APM architecture; needs an untrained and a trained SUM, each in front of an
    untrained and a trained APM."""
    sel = frame[(frame["target"] == "execution") & frame["metric"].isin(("exec_rate", "success"))
                & (frame["split"] == "all") & ~frame["apm"].map(_apm_is_context)
                & ~frame["sum"].map(lambda s: _column_role(s) is not None) & ~_through(frame)]
    if sel.empty:
        return "no learned SUM in front of a learned APM"
    sel = sel.assign(sum_regime=[sum_regime(r) or apm_regime(r) for r in sel["regime"]],
                     apm_col=[_regime_column(apm_regime(r), o)
                              for r, o in zip(sel["regime"], sel["objective"], strict=True)],
                     arch=sel["apm"].map(_arch))
    have = sorted(set(zip(sel["sum_regime"], sel["apm_col"], strict=True)))
    sum_regs = sorted(set(sel["sum_regime"]), key=lambda r: (_REGIME_ORDER.get(r, 9), r))
    apm_cols = sorted(set(sel["apm_col"]), key=lambda c: (
        _REGIME_ORDER.get(next((r for r in REGIMES if c.startswith(r)), ""), 9), c))
    if len(sum_regs) < 2 or len(apm_cols) < 2:
        return ("needs an untrained and a trained SUM, each in front of an untrained and a "
                "trained APM; these runs have (SUM regime, APM regime): "
                + "; ".join(f"({a}, {b})" for a, b in have))
    if sel.groupby(["arch", "sum_regime", "apm_col"])["apm"].nunique().max() > 1 or \
            sel.groupby(["arch", "sum_regime", "apm_col"])["sum"].nunique().max() > 1:
        return ("a (SUM regime, APM regime) cell would pool two checkpoints of one "
                "architecture: the 2×2 needs one SUM and one APM checkpoint per regime")
    stem, title, vocab_note = _regime_names(set(sel["sum_regime"]) | {
        apm_regime(r) for r in sel["regime"]})
    columns = [Column(f"{c}|{m}", METRIC_LABELS[m], group=f"APM {c}")
               for c in apm_cols for m in ("exec_rate", "success")]
    avg = _seed_cells(env_mean(sel.drop(columns=["sum_regime", "apm_col", "arch"])).assign(
        sum_regime=lambda f: [sum_regime(r) or apm_regime(r) for r in f["regime"]],
        apm_col=lambda f: [_regime_column(apm_regime(r), o)
                           for r, o in zip(f["regime"], f["objective"], strict=True)],
        arch=lambda f: f["apm"].map(_arch)), ["arch", "sum_regime", "apm_col", "metric"],
        decimals)
    blocks = []
    for arch in sorted(sel["arch"].unique()):
        rows = []
        for reg in sum_regs:
            vals = [avg.get((arch, reg, *c.key.split("|", 1)), Cell("absent")) for c in columns]
            rows.append(Row(f"SUM {reg}", tuple(vals)))
        blocks.append(Block(arch, tuple(rows)))
    blocks = list(highlight(blocks, columns, top_rows="none"))
    cells = "; ".join(sorted({f"{a}: SUM {model_label(s)} ({r}), APM {model_label(p)} ({c})"
                              for a, s, r, p, c in zip(sel["arch"], sel["sum"], sel["sum_regime"],
                                                       sel["apm"], sel["apm_col"], strict=True)}))
    return Table(
        f"table5_{stem}_2x2", f"{title}, SUM × APM",
        "Execution rate and success rate by SUM regime (rows) and APM regime (columns), "
        "averaged over environments.",
        "APM", "SUM regime", tuple(columns), tuple(blocks),
        notes=_notes(sel.drop(columns=["sum_regime", "apm_col", "arch"]), facts, blocks,
                     metrics=("exec_rate", "success"), averaged=True,
                     extra=(vocab_note, REGIME_NOTE, f"Checkpoints per cell: {cells}.")),
    )


#: hyper-parameter table columns: (key in the manifest's training summary, header)
_HPARAMS = (("arch", "arch"), ("parameters", "parameters"), ("regime", "regime"),
            ("objective", "objective"), ("init", "init"), ("steps", "steps"), ("lr", "lr"),
            ("weight_decay", "weight decay"), ("warmup_steps", "warm-up"),
            ("batch_size", "batch"), ("samples", "samples"), ("n_train", "train episodes"),
            ("seed", "seed"))


def table6_hyperparameters(frame: pd.DataFrame, *, decimals: int = 2,
                           facts: ReportFacts | None = None) -> Table | str:
    """The training settings of every checkpoint the runs used, from the training cards the
    run manifests record (``models.<role>.training``)."""
    del frame, decimals
    if facts is None or not facts.trained:
        return ("no run manifest records a training card (models.sum/apm.training: runs made "
                "before vheval recorded it, or only baselines)")
    columns = [Column(k, h) for k, h in _HPARAMS]
    blocks = []
    for role in ("sum", "apm"):
        rows = []
        for t in sorted((t for t in facts.trained if t.role == role), key=lambda t: t.spec):
            settings = dict(t.summary.get("settings") or {})
            flat = {**t.summary, **{k.rpartition(".")[2]: v for k, v in settings.items()}}
            cells = []
            for key, _ in _HPARAMS:
                value = flat.get(key)
                text = ("–" if value is None else f"{value:,}" if key == "parameters"
                        and isinstance(value, int) else str(value))
                cells.append(Cell("ok", n_trials=1, mean_text=text))
            rows.append(Row(model_label(t.spec), tuple(cells)))
        if rows:
            blocks.append(Block(role.upper(), tuple(rows)))
    return Table(
        "table6_hyperparameters", "Training settings of every checkpoint",
        "Architecture, size, regime and training settings of each checkpoint the runs used.",
        "module", "checkpoint", tuple(columns), tuple(blocks),
        notes=(("From the training cards recorded in the run manifests (models.<role>."
               "training); trials of one configuration share their settings except the seed "
               "(the first trial's is shown)."), REGIME_NOTE,
               ("batch = the objective's batch size (imitation or REINFORCE); samples = "
               "REINFORCE samples per episode; – = not applicable.")),
    )


#: every layout in output order: (layout id, builder); the id names a layout that could not
#: be built (a built table's id can say more, e.g. Table 5's regimes)
LAYOUTS: tuple[tuple[str, Callable[..., Table | str]], ...] = (
    ("table1_env_blocks", table1),
    ("table2_apm_sum", table2),
    ("table3_exec_apm_sum", table3_matrix),
    ("table3_exec_sum_env", table3_envs),
    ("table3_reinforce_sum_env", table3_reinforce_sum),
    ("table4_success_methods", table4_methods),
    ("table4_success_objectives", table4_objectives),
    ("table5_regimes_exec", table5_exec),
    ("table5_regimes_success", table5_success),
    ("table5_regimes_2x2", table5_square),
    ("table6_hyperparameters", table6_hyperparameters),
)


def _numbers(tables: Sequence[Table]) -> list[Table]:
    """Each table's printed number from its id: ``tableN`` plus a, b, ... when several
    tables share N (so the PDF's "Table 3b" is the file ``table3_...``)."""
    from dataclasses import replace

    def n_of(t: Table) -> str:
        m = re.match(r"table(\d+)", t.id)
        return m.group(1) if m else t.id

    shared: dict[str, int] = {}
    for t in tables:
        shared[n_of(t)] = shared.get(n_of(t), 0) + 1
    seen: dict[str, int] = {}
    out = []
    for t in tables:
        n = n_of(t)
        seen[n] = seen.get(n, 0) + 1
        out.append(replace(t, number=n if shared[n] == 1 else f"{n}{'abcdefgh'[seen[n] - 1]}"))
    return out


def build_tables(frame: pd.DataFrame, *, decimals: int = 2,
                 facts: ReportFacts | None = None) -> TableSet:
    """Every layout the frame can fill; the others listed with the reason. ``facts`` (from
    :func:`vheval.report.facts.gather_facts`) adds collapse flags, floors, ceilings, training
    notes and the hyper-parameter table; without it those are left out."""
    tables: list[Table] = []
    skipped: list[tuple[str, str]] = []
    for table_id, build in LAYOUTS:
        result = build(frame, decimals=decimals, facts=facts)
        if isinstance(result, Table):
            tables.append(result)
        else:
            skipped.append((table_id, result))
    return TableSet(tuple(_numbers(tables)), tuple(skipped))

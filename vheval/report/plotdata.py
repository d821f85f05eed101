"""What the HTML report's plots draw: per configuration, trials aggregated as the tables do.

A configuration is one value of :data:`~vheval.report.frame.CONFIG_FIELDS`; its trials are the
``trial`` column (independent training runs). Every value here is computed the way a table cell
is (:func:`~vheval.report.table.make_cell`): per trial the mean over decoding seeds, then mean ±
std across trials (ddof=1), ×100, with the table's printed text. So a bar reads exactly what the
matching table cell prints (Table 1's Execution Rate cell for a configuration and environment,
its Average row for the Average bar).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import pandas as pd

from vheval.report.frame import CONFIG_FIELDS
from vheval.report.layouts import (
    env_label,
    env_mean,
    env_sort_key,
    model_label,
    objective_label,
    row_role,
)
from vheval.report.table import Cell, make_cell

__all__ = [
    "Config",
    "Facet",
    "configs",
    "env_facets",
    "error_facets",
    "length_facets",
    "overview",
    "run_keys",
]

ConfigKey = tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Config:
    """One configuration as the report shows it."""

    key: ConfigKey
    """Its values of ``CONFIG_FIELDS``."""
    label: str
    """The label Table 1 gives its block (the varying fields, ``[reference]``/``[baseline]``)."""
    role: str | None
    """``reference``, ``baseline`` or ``None`` (a learned model)."""
    trials: tuple[str, ...]
    """Its trial names (``apm seed-0``; ``""`` for a single unnamed trial)."""
    mark: str = ""
    """What Table 1 says its block is beyond the label (``[collapsed: ...]``), if anything."""


@dataclass(frozen=True, slots=True)
class Facet:
    """One configuration's values: (group label, cell) per bar or point, in drawing order."""

    config: Config
    items: tuple[tuple[str, Cell], ...]


def _label(values: Mapping[str, str], fields: Sequence[str]) -> str:
    parts = [objective_label(values[f]) if f == "objective"
             else model_label(values[f]) if f in ("sum", "apm") else values[f] for f in fields]
    role = row_role(dict(values))
    return " / ".join(parts) + (f" [{role}]" if role else "")


def configs(frame: pd.DataFrame,
            table_marks: Mapping[str, tuple[str | None, str]] | None = None) -> list[Config]:
    """Every configuration of the frame, in Table 1's block order (sorted by the varying
    fields), labelled as Table 1 labels its blocks. ``table_marks`` (block label -> (row role,
    mark), from Table 1) overrides the role and adds the mark where a block has one (a
    collapsed configuration is only known from its records)."""
    fields = [f for f in CONFIG_FIELDS if frame[f].nunique() > 1] or ["sum"]
    keys = frame[list(CONFIG_FIELDS)].drop_duplicates()
    keys = keys.sort_values(fields, kind="stable")
    out = []
    for row in keys.itertuples(index=False):
        values = dict(zip(CONFIG_FIELDS, map(str, row), strict=True))
        sub = frame
        for f in CONFIG_FIELDS:
            sub = sub[sub[f] == values[f]]
        trials = tuple(sorted({str(t) for t in sub["trial"]}))
        label = _label(values, fields)
        role, mark = (table_marks or {}).get(label, (None, ""))
        out.append(Config(tuple(values[f] for f in CONFIG_FIELDS), label,
                          role or row_role(values), trials, mark))
    return out


def _cells(frame: pd.DataFrame, by: str, decimals: int) -> dict[tuple[ConfigKey, str], Cell]:
    """Per (configuration, ``by`` value): per trial the mean over decoding seeds (NaN if any
    seed is NaN), then one cell across trials."""
    out: dict[tuple[ConfigKey, str], Cell] = {}
    if frame.empty:
        return out
    for key, group in frame.groupby([*CONFIG_FIELDS, by], sort=False):
        per_trial = [float("nan") if g["value"].isna().any() else float(g["value"].mean())
                     for _, g in group.groupby("trial", sort=True)]
        cfg = tuple(str(k) for k in key[:-1])
        out[(cfg, str(key[-1]))] = make_cell(per_trial, decimals=decimals)
    return out


def _execution(frame: pd.DataFrame, metric: str) -> pd.DataFrame:
    return frame[(frame["target"] == "execution") & (frame["metric"] == metric)
                 & (frame["split"] == "all")]


AVERAGE = "Average"


def env_facets(frame: pd.DataFrame, metric: str, *, decimals: int = 2,
               cfgs: Sequence[Config] | None = None) -> list[Facet]:
    """Per configuration: ``metric`` per environment, then the Average over environments
    (Table 1's rows), each a cell over trials. Empty when no run has the metric."""
    sel = _execution(frame, metric)
    per_env = sel[sel["env"] != "all"]
    if per_env.empty:
        return []
    envs = sorted(per_env["env"].unique(), key=env_sort_key)
    cells = _cells(per_env, "env", decimals)
    avg = _cells(env_mean(sel).assign(_avg=AVERAGE), "_avg", decimals)
    out = []
    for cfg in (configs(frame) if cfgs is None else cfgs):
        items = [(env_label(e).replace("Environment ", "Env "), cells[(cfg.key, e)])
                 for e in envs if (cfg.key, e) in cells]
        if (cfg.key, AVERAGE) in avg:
            items.append((AVERAGE, avg[(cfg.key, AVERAGE)]))
        if items:
            out.append(Facet(cfg, tuple(items)))
    return out


def overview(facets: Iterable[Facet]) -> list[tuple[Config, Cell]]:
    """The Average bar of each facet: one value per configuration."""
    return [(f.config, cell) for f in facets for group, cell in f.items if group == AVERAGE]


def error_facets(frame: pd.DataFrame, *, decimals: int = 2,
                 cfgs: Sequence[Config] | None = None) -> list[Facet]:
    """Per configuration: the share of all episodes in each error category (env ``all``)."""
    sel = frame[(frame["target"] == "execution") & frame["metric"].str.startswith("error:")
                & (frame["split"] == "all") & (frame["env"] == "all")]
    if sel.empty:
        return []
    cats = sorted(sel["metric"].unique())
    cells = _cells(sel, "metric", decimals)
    out = []
    for cfg in (configs(frame) if cfgs is None else cfgs):
        items = [(c[len("error:"):], cells[(cfg.key, c)]) for c in cats if (cfg.key, c) in cells]
        if items:
            out.append(Facet(cfg, tuple(items)))
    return out


#: per run: its configuration and trial (``run`` column of the frame)
RunKeys = Mapping[str, tuple[ConfigKey, str]]


def run_keys(frame: pd.DataFrame) -> dict[str, tuple[ConfigKey, str]]:
    """``run`` -> (configuration, trial), from the frame's first row of each run."""
    first = frame.drop_duplicates("run")
    return {str(r["run"]): (tuple(str(r[f]) for f in CONFIG_FIELDS), str(r["trial"]))
            for _, r in first.iterrows()}


#: (configuration, trial) -> gold program length -> execution rates of its records
Lengths = Mapping[tuple[ConfigKey, str], Mapping[int, Sequence[float]]]


def length_facets(frame: pd.DataFrame, lengths: Lengths, *, decimals: int = 2,
                  cfgs: Sequence[Config] | None = None) -> list[Facet]:
    """Per configuration: execution rate per gold program length. Per trial the mean over all
    its records of that length (every decoding seed), then a cell across trials; the group label
    is the length, ``n`` episodes per trial in :func:`length_counts`."""
    out = []
    for cfg in (configs(frame) if cfgs is None else cfgs):
        by_len: dict[int, list[float]] = defaultdict(list)
        for trial in cfg.trials:
            for k, vals in lengths.get((cfg.key, trial), {}).items():
                if vals:
                    by_len[k].append(sum(vals) / len(vals))
        if not by_len:
            continue
        items = []
        for k in sorted(by_len):
            per_trial = by_len[k]
            # a length some trial never saw is left out rather than averaged over fewer trials
            if len(per_trial) == len(cfg.trials):
                items.append((str(k), make_cell(per_trial, decimals=decimals)))
        if items:
            out.append(Facet(cfg, tuple(items)))
    return out

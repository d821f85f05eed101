"""The self-contained HTML report: sortable tables, inline-SVG plots, a per-episode browser.

One file, no network: CSS and JS are inline, observation thumbnails are ``data:`` URIs, and a
Content-Security-Policy allows only our own script (by hash), inline styles and ``data:``
images. Model outputs are untrusted: they are only ever emitted through Jinja's autoescaping (and
read back by the script via ``textContent``/attributes, never ``innerHTML``), and the CSP blocks
any inline script or event handler that slipped through all the same.
"""

from __future__ import annotations

import base64
import hashlib
import io
import re
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from markupsafe import Markup

from vheval.report.frame import RunSource, iter_records
from vheval.report.layouts import METRIC_LABELS, TableSet
from vheval.report.plotdata import (
    Config,
    Facet,
    configs,
    env_facets,
    error_facets,
    length_facets,
    overview,
    run_keys,
)
from vheval.report.render import TEMPLATES, html_env, render_html_table
from vheval.report.shorten import short_labels
from vheval.report.svg import CHAR_W, ROLE_COLOURS, Bar, Point, hbar_chart, line_chart

__all__ = ["EpisodeView", "RunView", "StepView", "episode_views", "render_report_html"]

_THUMB = (192, 144)
_STEP_RE = re.compile(r"^\s*\[")
_LINES = re.compile(r"\r\n|\r|\n")  # the program parser's line breaks (not str.splitlines)


@dataclass(frozen=True, slots=True)
class StepView:
    """One predicted step as the browser shows it."""

    index: int
    text: str
    state: str
    """``ok``, ``fail`` (the first failing step, highlighted) or ``skipped`` (after it)."""
    error_category: str | None
    error: str | None


@dataclass(frozen=True, slots=True)
class EpisodeView:
    """One (episode, seed) record, flattened for the template (all strings untrusted)."""

    run: str
    """The configuration's label."""
    trial: str
    """The trial (training run) of the configuration, ``""`` when it has one unnamed trial."""
    config_id: str
    """The configuration's id in the page (the browser's configuration selector)."""
    episode_id: str
    env: str
    seed: int
    split: str
    task_title: str
    summary: str
    reference_summary: str
    predicted: tuple[StepView, ...]
    predicted_raw: str
    gold: tuple[str, ...]
    executable: bool
    success: bool | None
    exec_rate: float | None
    error_category: str | None
    failure_stage: str | None
    thumbnail: str | None
    """CSS class of the observation thumbnail (see :class:`Thumbnails`), or ``None``."""

    @property
    def status(self) -> str:
        """``success``, ``executable`` or ``failed`` (the browser's filter)."""
        if self.success:
            return "success"
        return "executable" if self.executable else "failed"

    @property
    def search(self) -> str:
        """Lower-cased text the filter box matches against."""
        return " ".join([self.run, self.trial, self.episode_id, self.env, self.split, self.task_title,
                         self.error_category or "", self.status]).lower()


def _str(value: Any) -> str:
    return "" if value is None else str(value)


class Thumbnails:
    """Observation thumbnails, each distinct image stored once (by content hash).

    The page defines one CSS class per image (``background-image: url(data:...)``) and episodes
    reference the class, so an observation shared by seeds and runs is inlined once.
    """

    def __init__(self, roots: Sequence[Path] = ()) -> None:
        self._roots = [r.resolve() for r in roots]
        self._by_path: dict[Path, str | None] = {}
        self._by_digest: dict[str, str] = {}
        #: class name -> (data URI, width, height), in first-use order
        self.images: dict[str, tuple[str, int, int]] = {}

    def get(self, run_dir: Path | None, rel: Any) -> str | None:
        """The CSS class of the record's observation, or ``None`` (absent, unreadable, or
        outside the run dir and the allowed roots: a record cannot make us read other files)."""
        if run_dir is None or not isinstance(rel, str) or not rel:
            return None
        root = run_dir.resolve()
        path = (root / rel).resolve()
        if not any(path.is_relative_to(r) for r in (root, *self._roots)) or not path.is_file():
            return None
        if path not in self._by_path:
            self._by_path[path] = self._load(path)
        return self._by_path[path]

    def _load(self, path: Path) -> str | None:
        from PIL import Image, UnidentifiedImageError

        try:
            raw = path.read_bytes()
            with Image.open(io.BytesIO(raw)) as opened:
                img = opened.convert("RGB")
        except (OSError, UnidentifiedImageError, ValueError, Image.DecompressionBombError):
            return None
        digest = hashlib.sha256(raw).hexdigest()
        if digest not in self._by_digest:
            img.thumbnail(_THUMB)
            buf = io.BytesIO()
            img.save(buf, format="PNG", optimize=True)
            name = f"th{len(self.images)}"
            uri = "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()
            self.images[name] = (uri, img.width, img.height)
            self._by_digest[digest] = name
        return self._by_digest[digest]


def _steps(rec: Mapping[str, Any]) -> tuple[StepView, ...]:
    raw = rec.get("steps")
    if not isinstance(raw, list):
        return ()
    fail = rec.get("first_failed_step")
    out = []
    for i, step in enumerate(raw):
        if not isinstance(step, Mapping):
            continue
        index = step.get("index", i)
        index = index if isinstance(index, int) else i
        if isinstance(fail, int) and index == fail:
            state = "fail"
        elif isinstance(fail, int) and index > fail:
            state = "skipped"
        else:
            state = "ok" if step.get("ok", True) else "fail"
        category = step.get("error_category")
        if state == "fail" and category is None:
            category = rec.get("error_category")
        out.append(StepView(index, _str(step.get("text")), state,
                            None if category is None else str(category),
                            None if step.get("error") is None else str(step.get("error"))))
    return tuple(out)


def _float(value: Any) -> float | None:
    if isinstance(value, bool):
        return float(value)
    return float(value) if isinstance(value, int | float) else None


@dataclass(frozen=True, slots=True)
class RunView:
    """What the episode browser needs of one run: its configuration label and trial."""

    config: str
    """The configuration's (short) label."""
    trial: str
    """The trial's name (``apm seed-1``), ``""`` for a configuration's only, unnamed trial."""

    @property
    def name(self) -> str:
        """``configuration (trial)``, or the configuration alone."""
        return self.config + (f" ({self.trial})" if self.trial else "")

    config_id: str = ""
    """The configuration's id in the page (``c3``: the episode browser's selector value)."""


def episode_views(sources: Sequence[RunSource], runs: Mapping[str, RunView], *,
                  max_episodes: int, thumbs: Thumbnails
                  ) -> tuple[list[EpisodeView], int, dict[str, dict[int, list[float]]]]:
    """Flatten records of every source: the first ``max_episodes // len(sources)`` (at least
    one) of each run, so every trial of every configuration is represented in the browser.

    Observation images go through ``thumbs`` (read only inside each run directory or its
    allowed roots, e.g. the folder of pre-rendered observations).

    Returns:
        (views, total records, per run key: gold program length -> execution rates (fractions)
        over *all* of its records).
    """
    views: list[EpisodeView] = []
    total = 0
    with_records = [s for s in sources if s.records is not None]
    per_run = max(1, max_episodes // max(len(with_records), 1))
    lengths: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    for source in with_records:
        assert source.records is not None
        key = str(source.run_dir or source.scores)
        run = runs.get(key, RunView(key, ""))
        shown = 0
        for rec in iter_records(source.records):
            total += 1
            gold = [ln.strip() for ln in _LINES.split(_str(rec.get("gold_program")))
                    if ln.strip()]
            rate = _float(rec.get("exec_rate"))
            if rate is not None and gold:
                lengths[key][sum(1 for ln in gold if _STEP_RE.match(ln))].append(rate)
            if shown >= per_run:
                continue
            shown += 1
            success = rec.get("success")
            views.append(EpisodeView(
                run=run.config, trial=run.trial, config_id=run.config_id, episode_id=_str(rec["episode_id"]),
                env=_str(rec["env_id"]), seed=int(rec["seed"]), split=_str(rec.get("split")),
                task_title=_str(rec.get("task_title")), summary=_str(rec.get("summary")),
                reference_summary=_str(rec.get("reference_summary")),
                predicted=_steps(rec), predicted_raw=_str(rec.get("predicted_program")),
                gold=tuple(gold), executable=rec.get("executable") is True,
                success=success if isinstance(success, bool) else None,
                exec_rate=rate,
                error_category=None if rec.get("error_category") is None
                else str(rec["error_category"]),
                failure_stage=None if rec.get("failure_stage") is None
                else str(rec["failure_stage"]),
                thumbnail=thumbs.get(source.run_dir, rec.get("observation")),
            ))
    return views, total, lengths


@dataclass(frozen=True, slots=True)
class FacetView:
    """One small multiple: a configuration's chart under its (short) label."""

    label: str
    full_label: str
    role: str | None
    mark: str
    n_trials: int
    svg: Markup


@dataclass(frozen=True, slots=True)
class PlotView:
    """One plot section: an optional one-bar-per-configuration overview, then small multiples
    (one per configuration, same axes)."""

    id: str
    title: str
    note: str
    overview: Markup | None
    facets: tuple[FacetView, ...]


_AGG = ("Each value is a configuration's mean over its trials (independent training runs; each "
        "trial's value is its mean over decoding seeds), the whisker ± the std across trials "
        "(ddof=1; none for one trial or identical trials), as in the tables; hover a bar for "
        "its value and n.")


_ROLE_TEXT: dict[str | None, str] = {
    None: "learned model",
    "reference": "reference (gold program, oracle summary): an upper bound, not a competitor",
    "baseline": "baseline (retrieval, empty program): what a learned model should beat",
    "collapsed": "collapsed: (nearly) one program for every episode",
    "untrained": "untrained (random init): nothing learned",
}


def _colour(cfg: Config) -> str:
    return ROLE_COLOURS.get(cfg.role, ROLE_COLOURS[None])


def _overview(facets: Sequence[Facet], short: Mapping[str, str], what: str) -> Markup | None:
    rows = overview(facets)
    if not rows:
        return None
    longest = max(len(short[c.label]) for c, _ in rows)
    label_w = int(min(max(longest * CHAR_W + 16, 120), 520))
    bars = [Bar(short[c.label], cell, _colour(c), tooltip=c.label,
                data=(("config", c.label), ("group", "Average"))) for c, cell in rows]
    return hbar_chart(bars, title=f"{what}, Average over environments: one bar per configuration",
                      x_label=f"{what} ×100", width=1000, label_width=label_w)


def _facet_views(facets: Sequence[Facet], short: Mapping[str, str], x_label: str,
                 label_w: int, notes: Mapping[tuple[str, str], str] | None = None
                 ) -> tuple[FacetView, ...]:
    out = []
    for facet in facets:
        cfg = facet.config
        bars = [Bar(group, cell, _colour(cfg), tooltip=f"{cfg.label} · {group}",
                    note=(notes or {}).get((cfg.label, group), ""),
                    data=(("config", cfg.label), ("group", group)))
                for group, cell in facet.items]
        out.append(FacetView(short[cfg.label], cfg.label, cfg.role, cfg.mark, len(cfg.trials),
                             hbar_chart(bars, title="", x_label=x_label, width=380,
                                        label_width=label_w)))
    return tuple(out)


def _env_plot(frame: pd.DataFrame, metric: str, short: Mapping[str, str],
              cfgs: Sequence[Config]) -> PlotView | None:
    facets = env_facets(frame, metric, cfgs=cfgs)
    if not facets:
        return None
    what = METRIC_LABELS[metric]
    extra = (" Table 1 prints the same values (its Execution Rate column)."
             if metric == "exec_rate" else "")
    return PlotView(f"plot-{metric}", f"{what} per configuration and environment",
                    f"{what} ×100 on split 'all'. {_AGG}{extra}",
                    _overview(facets, short, what),
                    _facet_views(facets, short, f"{what} ×100", 70))


def _error_plot(frame: pd.DataFrame, short: Mapping[str, str],
                cfgs: Sequence[Config]) -> PlotView | None:
    facets = error_facets(frame, cfgs=cfgs)
    if not facets:
        return None
    longest = max(len(g) for f in facets for g, _ in f.items)
    return PlotView("plot-errors", "Error categories per configuration",
                    f"Share of all episodes (×100) whose run stopped with each error category. "
                    f"{_AGG}", None,
                    _facet_views(facets, short, "% of episodes",
                                 int(min(max(longest * CHAR_W + 12, 70), 200))))


def _length_plot(frame: pd.DataFrame, lengths: Mapping[str, Mapping[int, Sequence[float]]],
                 short: Mapping[str, str], cfgs: Sequence[Config]) -> PlotView | None:
    keys = run_keys(frame)
    by_trial: dict[tuple[tuple[str, ...], str], dict[int, list[float]]] = {}
    for run, per_len in lengths.items():
        if run in keys:
            slot = by_trial.setdefault(keys[run], {})
            for k, vals in per_len.items():
                slot.setdefault(k, []).extend(vals)
    facets = length_facets(frame, by_trial, cfgs=cfgs)
    if not facets:
        return None
    views = []
    for facet in facets:
        cfg = facet.config
        counts = {k: sum(len(by_trial.get((cfg.key, t), {}).get(k, ())) for t in cfg.trials)
                  for k in {int(g) for g, _ in facet.items}}
        points = [Point(float(g), cell, f"{counts[int(g)]} records") for g, cell in facet.items]
        views.append(FacetView(short[cfg.label], cfg.label, cfg.role, cfg.mark, len(cfg.trials),
                               line_chart(points, x_label="gold program length (steps)",
                                          y_label="Execution Rate ×100", colour=_colour(cfg),
                                          label=cfg.label)))
    return PlotView("plot-length", "Execution rate over gold program length",
                    "Per configuration: each trial's execution rate over all its records whose "
                    "gold program has that many steps (every decoding seed), then mean ± std "
                    "across trials; a length not every trial saw is left out. From all records, "
                    "not only the episodes listed below.", None, tuple(views))


def _script() -> tuple[Markup, str]:
    js = (TEMPLATES / "report.js").read_text(encoding="utf-8")
    digest = base64.b64encode(hashlib.sha256(js.encode("utf-8")).digest()).decode()
    return Markup(js), f"'sha256-{digest}'"


def _table1_marks(tableset: TableSet) -> dict[str, tuple[str | None, str]]:
    """Table 1's block label -> (its rows' role, its mark): what the tables concluded about a
    configuration (collapsed, untrained) colours and captions its plots alike."""
    for table in tableset.tables:
        if table.id == "table1_env_blocks":
            return {b.label: (b.rows[0].role if b.rows else None, str(getattr(b, "mark", "")))
                    for b in table.blocks if b.label is not None}
    return {}


def _run_views(frame: pd.DataFrame, cfgs: Sequence[Config],
               short: Mapping[str, str]) -> dict[str, RunView]:
    index = {c.key: (short[c.label], f"c{i}") for i, c in enumerate(cfgs)}
    return {run: RunView(index[key][0], trial, index[key][1])
            for run, (key, trial) in run_keys(frame).items()}


def render_report_html(frame: pd.DataFrame, tableset: TableSet, sources: Sequence[RunSource],
                       *, title: str = "vheval report", max_episodes: int = 1000,
                       image_roots: Sequence[Path] = ()) -> str:
    """The whole page as one string (autoescaped template ``report.html.j2``)."""
    cfgs = configs(frame, _table1_marks(tableset))
    short = short_labels(c.label for c in cfgs)
    runs = _run_views(frame, cfgs, short)
    thumbs = Thumbnails(image_roots)
    views, total, lengths = episode_views(sources, runs, max_episodes=max_episodes,
                                          thumbs=thumbs)
    plots = [p for p in (_env_plot(frame, "exec_rate", short, cfgs),
                         _env_plot(frame, "success", short, cfgs),
                         _error_plot(frame, short, cfgs),
                         _length_plot(frame, lengths, short, cfgs)) if p is not None]
    script, script_hash = _script()
    css = Markup((TEMPLATES / "report.css").read_text(encoding="utf-8"))
    run_list = [{"label": runs.get(str(s.run_dir or s.scores), RunView(str(s.scores), "")).name,
                 "path": str(s.run_dir or s.scores),
                 "records": s.records is not None} for s in sources]
    trials = sorted({v.trial for v in views if v.trial})
    roles = sorted({c.role for c in cfgs if c.role})
    return html_env().get_template("report.html.j2").render(
        title=title, tables=[render_html_table(t) for t in tableset.tables],
        skipped=tableset.skipped, plots=plots, episodes=views, total_episodes=total,
        per_run=max(1, max_episodes // max(sum(s.records is not None for s in sources), 1)),
        runs=run_list, n_configs=len(cfgs), configs=[(f"c{i}", c.label, short[c.label]) for i, c in enumerate(cfgs)],
        trials=trials, role_colours=ROLE_COLOURS,
        legend=[(ROLE_COLOURS[r], _ROLE_TEXT[r]) for r in (None, *roles) if r in _ROLE_TEXT],
        css=css, script=script, script_hash=script_hash, thumbs=thumbs.images,
    )

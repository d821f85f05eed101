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

from vheval.metrics.stats import mean_std
from vheval.report.frame import CONFIG_FIELDS, RunSource, iter_records
from vheval.report.layouts import (
    METRIC_LABELS,
    TableSet,
    env_label,
    env_sort_key,
    model_label,
    objective_label,
)
from vheval.report.render import TEMPLATES, html_env, render_html_table
from vheval.report.svg import LineSeries, Series, bar_chart, line_chart

__all__ = ["EpisodeView", "StepView", "episode_views", "render_report_html"]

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
        return " ".join([self.run, self.episode_id, self.env, self.split, self.task_title,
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


_Lengths = dict[str, dict[int, list[float]]]


def episode_views(sources: Sequence[RunSource], labels: Mapping[str, str], *,
                  max_episodes: int, thumbs: Thumbnails
                  ) -> tuple[list[EpisodeView], int, _Lengths]:
    """Flatten records of every source (up to ``max_episodes``).

    Observation images go through ``thumbs`` (read only inside each run directory or its
    allowed roots, e.g. the folder of pre-rendered observations).

    Returns:
        (views, total records, exec rate ×100 per run label and gold length over *all* records).
    """
    views: list[EpisodeView] = []
    total = 0
    lengths: _Lengths = defaultdict(lambda: defaultdict(list))
    for source in sources:
        if source.records is None:
            continue
        key = str(source.run_dir or source.scores)
        label = labels.get(key, key)
        for rec in iter_records(source.records):
            total += 1
            gold = [ln.strip() for ln in _LINES.split(_str(rec.get("gold_program")))
                    if ln.strip()]
            rate = _float(rec.get("exec_rate"))
            if rate is not None and gold:
                lengths[label][sum(1 for ln in gold if _STEP_RE.match(ln))].append(rate * 100)
            if len(views) >= max_episodes:
                continue
            success = rec.get("success")
            views.append(EpisodeView(
                run=label, episode_id=_str(rec["episode_id"]),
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


def _run_labels(frame: pd.DataFrame) -> dict[str, str]:
    varying = [f for f in CONFIG_FIELDS if frame[f].nunique() > 1] or ["sum", "apm"]
    out = {}
    for run, group in frame.groupby("run", sort=False):
        first = group.iloc[0]
        out[str(run)] = " / ".join(objective_label(str(first[f])) if f == "objective"
                                   else model_label(str(first[f])) if f in ("sum", "apm")
                                   else str(first[f]) for f in varying)
    return out


def _env_bars(frame: pd.DataFrame, labels: Mapping[str, str], metric: str) -> Markup | None:
    sel = frame[(frame["target"] == "execution") & (frame["metric"] == metric)
                & (frame["split"] == "all") & (frame["env"] != "all")]
    if sel.empty:
        return None
    envs = sorted(sel["env"].unique(), key=env_sort_key)
    series = []
    for run, group in sel.groupby("run", sort=False):
        vals: list[float | None] = []
        errs: list[float | None] = []
        for env in envs:
            v = group.loc[group["env"] == env, "value"].dropna().to_numpy() * 100
            if len(v) == 0:
                vals.append(None)
                errs.append(None)
                continue
            stats = mean_std(v)
            vals.append(stats.mean)
            errs.append(stats.std)
        series.append(Series(labels[str(run)], tuple(vals), tuple(errs)))
    return bar_chart([env_label(e).replace("Environment ", "Env ") for e in envs], series,
                     title=f"{METRIC_LABELS[metric]} per environment (mean ± std over seeds, ddof=1)",
                     y_label=f"{METRIC_LABELS[metric]} ×100", y_max=100.0)


def _error_bars(frame: pd.DataFrame, labels: Mapping[str, str]) -> Markup | None:
    sel = frame[(frame["target"] == "execution") & frame["metric"].str.startswith("error:")
                & (frame["split"] == "all") & (frame["env"] == "all")]
    if sel.empty:
        return None
    cats = sorted(sel["metric"].unique())
    series = []
    for run, group in sel.groupby("run", sort=False):
        means = group.groupby("metric")["value"].mean() * 100
        series.append(Series(labels[str(run)],
                             tuple(float(means[c]) if c in means and pd.notna(means[c]) else None
                                   for c in cats),
                             tuple(None for _ in cats)))
    return bar_chart([c[len("error:"):] for c in cats], series,
                     title="Error categories (share of all episodes, mean over seeds)",
                     y_label="% of episodes")


def _length_lines(acc: _Lengths) -> Markup | None:
    if not acc:
        return None
    series = [LineSeries(run, tuple((float(k), sum(vals) / len(vals), len(vals))
                                    for k, vals in sorted(points.items())))
              for run, points in acc.items()]
    return line_chart(series, title="Execution rate over gold program length",
                      x_label="gold program length (steps)", y_label="Execution rate ×100")


def _script() -> tuple[Markup, str]:
    js = (TEMPLATES / "report.js").read_text(encoding="utf-8")
    digest = base64.b64encode(hashlib.sha256(js.encode("utf-8")).digest()).decode()
    return Markup(js), f"'sha256-{digest}'"


def render_report_html(frame: pd.DataFrame, tableset: TableSet, sources: Sequence[RunSource],
                       *, title: str = "vheval report", max_episodes: int = 2000,
                       image_roots: Sequence[Path] = ()) -> str:
    """The whole page as one string (autoescaped template ``report.html.j2``)."""
    labels = _run_labels(frame)
    thumbs = Thumbnails(image_roots)
    views, total, lengths = episode_views(sources, labels, max_episodes=max_episodes,
                                          thumbs=thumbs)
    plots = [p for p in (_env_bars(frame, labels, "exec_rate"),
                         _env_bars(frame, labels, "success"),
                         _error_bars(frame, labels), _length_lines(lengths)) if p is not None]
    script, script_hash = _script()
    css = Markup((TEMPLATES / "report.css").read_text(encoding="utf-8"))
    runs = [{"label": labels.get(str(s.run_dir or s.scores), str(s.scores)),
             "path": str(s.run_dir or s.scores),
             "records": s.records is not None} for s in sources]
    return html_env().get_template("report.html.j2").render(
        title=title, tables=[render_html_table(t) for t in tableset.tables],
        skipped=tableset.skipped, plots=plots, episodes=views, total_episodes=total,
        runs=runs, css=css, script=script, script_hash=script_hash, thumbs=thumbs.images,
    )

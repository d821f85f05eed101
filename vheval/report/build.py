"""Write a report directory: LaTeX tables, Markdown, CSV of the tidy frame, the HTML report.

Layout of ``OUT/``: ``tables/<table id>.tex`` (the table's float(s): caption, label, notes),
``tables/<table id>_tabular.tex`` (the bare tabular a paper ``\\input``-s), ``tables.tex``
(a standalone document with all of them, for pdflatex), ``report.md``, ``tidy.csv``,
``report.html``. Reading is from scores.json / records.jsonl only: nothing is re-scored.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from vheval.errors import ConfigError
from vheval.fileio import claim_output_dir, mark_output_dir, write_text_atomic
from vheval.report.facts import gather_facts
from vheval.report.frame import group_runs, load_frame, resolve_source
from vheval.report.layouts import build_tables
from vheval.report.render import (
    frame_to_csv,
    render_latex,
    render_latex_document,
    render_markdown,
    render_tabular,
)

__all__ = ["FORMATS", "ReportFiles", "parse_formats", "write_report"]

FORMATS = ("latex", "html", "md", "csv")


@dataclass(frozen=True, slots=True)
class ReportFiles:
    """What :func:`write_report` wrote."""

    out: Path
    files: tuple[Path, ...]
    """Every file written, in writing order."""
    tables: tuple[str, ...]
    """Ids of the tables rendered."""
    skipped: tuple[tuple[str, str], ...]
    """(table id, reason) for layouts the runs could not fill."""


def parse_formats(spec: str | Sequence[str]) -> tuple[str, ...]:
    """``"latex,md"`` -> ``("latex", "md")``; raises ``ConfigError`` naming unknown formats."""
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    chosen = tuple(dict.fromkeys(s.strip().lower() for s in items if s.strip()))
    unknown = [f for f in chosen if f not in FORMATS]
    if unknown or not chosen:
        raise ConfigError(f"unknown report format(s) {', '.join(unknown) or '(none)'}",
                          hint=f"choose from {','.join(FORMATS)}")
    return chosen


def _write(path: Path, text: str, files: list[Path]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, text)  # complete or absent, never a torn file
    files.append(path)


def write_report(
    paths: Sequence[str | Path],
    out: str | Path,
    *,
    formats: Sequence[str] = FORMATS,
    title: str = "vheval report",
    decimals: int = 2,
    max_episodes: int = 1000,
    image_roots: Sequence[str | Path] = (),
    separate: bool = False,
    force: bool = False,
) -> ReportFiles:
    """Read runs and write every requested format under ``out``.

    Args:
        paths: run directories or ``scores.json`` files.
        formats: any of :data:`FORMATS`.
        max_episodes: most episodes in the HTML episode browser, shared evenly by the runs (the
            first ``max_episodes // runs`` records of each; the page says when it cut).
        image_roots: folders besides each run dir that observation images may come from.
        separate: runs on different benchmarks / semantics profiles / episode sets get their
            own report each, under ``out/<benchmark>-<semantics>[-k]/`` (default: refuse them).
        force: write into an existing folder vheval did not write (``vheval.fileio.MARKER``).

    Raises:
        ConfigError: no runs, an unknown format, or (without ``separate``) runs that would mix
            benchmarks, semantics profiles or episode sets. DataError: a malformed run file.
    """
    formats = parse_formats(formats)
    out = claim_output_dir(out, kind="report", force=force, inputs=[*paths, *image_roots])
    if separate:
        groups = group_runs(paths)
        if len(groups) > 1:
            parts: list[Path] = []
            tables: list[str] = []
            skipped: list[tuple[str, str]] = []
            used: dict[str, int] = {}
            for info, members in groups:
                slug = f"{info.benchmark}-{info.semantics}"
                used[slug] = used.get(slug, 0) + 1
                sub = slug if used[slug] == 1 else f"{slug}-{used[slug]}"
                part = write_report(members, out / sub, formats=formats,
                                    title=f"{title} ({info.benchmark}, {info.semantics}, "
                                          f"{info.episodes})",
                                    decimals=decimals, max_episodes=max_episodes,
                                    image_roots=image_roots, force=force)
                parts += part.files
                tables += [f"{sub}/{t}" for t in part.tables]
                skipped += [(f"{sub}/{t}", r) for t, r in part.skipped]
            return ReportFiles(out, tuple(parts), tuple(tables), tuple(skipped))
    frame = load_frame(paths)
    tableset = build_tables(frame, decimals=decimals, facts=gather_facts(frame))
    mark_output_dir(out, kind="report")  # the folder is vheval's from now on
    files: list[Path] = []
    if "latex" in formats:
        for table in tableset.tables:
            _write(out / "tables" / f"{table.id}.tex", render_latex(table), files)
            _write(out / "tables" / f"{table.id}_tabular.tex", render_tabular(table), files)
        _write(out / "tables.tex", render_latex_document(tableset.tables), files)
    if "md" in formats:
        _write(out / "report.md", render_markdown(tableset.tables, title=title,
                                                            usage="latex" in formats), files)
    if "csv" in formats:
        _write(out / "tidy.csv", frame_to_csv(frame), files)
    if "html" in formats:
        from vheval.report.html import render_report_html

        sources = [resolve_source(p) for p in paths]
        _write(out / "report.html", render_report_html(
            frame, tableset, sources, title=title, max_episodes=max_episodes,
            image_roots=[Path(p) for p in image_roots]), files)
    return ReportFiles(out, tuple(files), tuple(t.id for t in tableset.tables),
                       tableset.skipped)

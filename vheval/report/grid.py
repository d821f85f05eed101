"""``vheval tables --grid``: expand a grid of configurations into runs, reuse finished ones, report.

A grid TOML names lists under ``[grid]`` (``sum``, ``apm``, ``objective``, ``regime``; and
``envs``, ``decoding_seeds``, ``split`` shared by every cell) and any other ``RunConfig`` setting under
``[run]``. Each (sum, apm, objective, regime) cell is one ``vheval.pipeline.RunConfig``; its run
directory lives under ``runs_dir`` (default ``OUT/runs``). Every cell goes through
``vheval.pipeline.run``, which returns a finished run untouched when nothing that affects it
changed (settings hash, data and training hashes, versions, commit, checkpoints, records digest:
nothing loaded, run or scored) and otherwise resumes it; cells with the same settings hash are
expanded once. Then every table, the HTML report and ``grid_manifest.json`` are written under
``OUT``. A model spec whose path ends in ``seed-*`` (``bart=ckpt/apm-il/seed-*``) names the
trials of one configuration (the checkpoints ``vheval train --seeds`` writes): it expands to one
cell per ``seed-N`` folder, and the tables pool them (mean ± std across trials). See
docs/design/report.md.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from vheval import __version__
from vheval.errors import ConfigError
from vheval.fileio import claim_output_dir, mark_output_dir, write_text_atomic
from vheval.report.build import FORMATS, ReportFiles, parse_formats, write_report
from vheval.report.frame import trial_name
from vheval.tomlfile import parse_toml

if TYPE_CHECKING:
    from vheval.pipeline import RunConfig
    from vheval.pipeline.backends import Backend

__all__ = ["GridCell", "GridResult", "GridSpec", "RunOutcome", "expand_grid", "load_grid",
           "run_grid"]

#: ``coupling`` (text | latent, issue 14) defaults to "auto" = the run default (text), so grids
#: that do not set it expand to the same configurations as before
_AXES = ("sum", "apm", "objective", "regime", "coupling")
#: an objective / regime the pipeline infers (the default when a grid does not set them)
AUTO = "auto"
_SHARED = ("envs", "decoding_seeds", "split")
_TRIAL_GLOB = "seed-*"
_TOP = {"name", "title", "runs_dir", "grid", "run", "cells"}


@dataclass(frozen=True, slots=True)
class GridSpec:
    """A parsed grid file."""

    path: Path
    name: str
    title: str
    axes: tuple[dict[str, tuple[str, ...]], ...]
    """Sub-grids: ``sum`` / ``apm`` / ``objective`` / ``regime`` -> values, each a cartesian
    product (``[grid]`` first, then every ``[[cells]]`` table, which inherits missing axes)."""
    shared: dict[str, Any]
    """``envs`` / ``seeds`` / ``split`` and every ``[run]`` setting, for every cell."""
    runs_dir: Path | None
    """Where cell run directories go; ``None`` = ``OUT/runs``."""
    digest: str
    """sha256 of the grid file (recorded in the manifest)."""


@dataclass(frozen=True, slots=True)
class GridCell:
    """One expanded configuration and what happened to it."""

    config: RunConfig
    run_dir: Path
    reused: bool
    """True when the pipeline produced no new record for the cell (a finished run reused)."""


@dataclass(frozen=True, slots=True)
class GridResult:
    """What ``vheval tables`` did."""

    cells: tuple[GridCell, ...]
    report: ReportFiles
    manifest: Path

    @property
    def n_reused(self) -> int:
        """Cells served from existing run directories."""
        return sum(c.reused for c in self.cells)


def _strings(value: Any, key: str, path: Path) -> tuple[str, ...]:
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not items or not all(
            isinstance(v, str) and v for v in items):
        raise ConfigError(f"{path}: grid.{key} must be a non-empty list of names, got {value!r}")
    if len(set(items)) != len(items):
        raise ConfigError(f"{path}: grid.{key} lists a value twice: {items}")
    return tuple(items)


def load_grid(path: str | Path) -> GridSpec:
    """Parse and check a grid TOML (unknown keys are errors that name the file).

    Raises:
        ConfigError: missing file, invalid TOML, unknown key or a bad value.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"grid file {path} does not exist") from None
    except OSError as exc:
        raise ConfigError(f"grid file {path} cannot be read: {exc}") from None
    doc = parse_toml(raw, path, what="grid file")  # (names a BOM, which TOML forbids)
    unknown = sorted(set(doc) - _TOP)
    if unknown:
        raise ConfigError(f"{path}: unknown top-level key(s) {', '.join(unknown)}",
                          hint=f"known: {', '.join(sorted(_TOP))}")
    grid = doc.get("grid", {})
    run = doc.get("run", {})
    if not isinstance(grid, dict) or not isinstance(run, dict):
        raise ConfigError(f"{path}: [grid] and [run] must be tables")
    if "seeds" in grid:
        raise ConfigError(
            f"{path}: [grid] seeds is ambiguous: trials (independent training runs) and "
            "decoding seeds are different axes",
            hint="name a configuration's trials in the model spec (apm = "
                 "[\"bart=ckpt/apm-il/seed-*\"], written by `vheval train --seeds 0,1,2`) and "
                 "sampling-decoder seeds as decoding_seeds = [0, 1, 2]")
    bad = sorted(set(grid) - set(_AXES) - set(_SHARED))
    if bad:
        raise ConfigError(f"{path}: unknown [grid] key(s) {', '.join(bad)}",
                          hint=f"known: {', '.join(_AXES + _SHARED)}; other settings go in [run]")
    clash = sorted(set(run) & (set(_AXES) | set(_SHARED) | {"output", "name"}))
    if clash:
        raise ConfigError(f"{path}: [run] may not set {', '.join(clash)} (grid axes / per-cell)")
    cells = doc.get("cells", [])
    if not isinstance(cells, list) or not all(isinstance(c, dict) for c in cells):
        raise ConfigError(f"{path}: [[cells]] must be an array of tables")
    if not cells and ("sum" not in grid or "apm" not in grid):
        raise ConfigError(f"{path}: [grid] needs at least 'sum' and 'apm' lists (or [[cells]])")
    defaults = {"sum": grid.get("sum"), "apm": grid.get("apm"),
                "objective": grid.get("objective", [AUTO]),
                "regime": grid.get("regime", [AUTO]), "coupling": grid.get("coupling", [AUTO])}
    axes: list[dict[str, tuple[str, ...]]] = []
    if "sum" in grid or "apm" in grid:
        axes.append({k: _strings(defaults[k], k, path) for k in _AXES})
    for i, cell in enumerate(cells):
        extra = sorted(set(cell) - set(_AXES))
        if extra:
            raise ConfigError(f"{path}: cells[{i}] has unknown key(s) {', '.join(extra)}",
                              hint=f"a cell sets {', '.join(_AXES)}")
        axes.append({k: _strings(cell.get(k, defaults[k]), f"cells[{i}].{k}", path)
                     for k in _AXES})
    split = grid.get("split", "all")
    if not isinstance(split, str):
        raise ConfigError(f"{path}: grid.split must be one of all, in-distribution, novel "
                          "(every run reports per-split rows anyway)")
    # tables report the test partition unless the grid says otherwise
    shared = {"eval_set": "test", **run, "split": split}
    if "envs" in grid:
        shared["envs"] = grid["envs"]
    if "decoding_seeds" in grid:
        shared["seeds"] = grid["decoding_seeds"]
    name = doc.get("name", path.stem)
    runs_dir = doc.get("runs_dir")
    if not isinstance(name, str) or (runs_dir is not None and not isinstance(runs_dir, str)):
        raise ConfigError(f"{path}: name and runs_dir must be strings")
    return GridSpec(path, name, str(doc.get("title", f"vheval tables: {name}")), tuple(axes),
                    shared,
                    None if runs_dir is None else (path.parent / runs_dir),
                    hashlib.sha256(raw).hexdigest())


def expand_trials(spec: str, where: str) -> tuple[str, ...]:
    """``NAME=DIR/seed-*`` -> every ``NAME=DIR/seed-N`` folder, ordered by N; other specs as is.

    Each trial folder must hold a ``training_card.json`` whose ``seed`` is N (so a copied or
    renamed folder cannot pose as another trial).

    Raises:
        ConfigError: no folder matches, or a card is missing or disagrees (names the folder).
    """
    name, sep, arg = spec.partition("=")
    if not sep or "*" not in arg:
        return (spec,)
    root = Path(arg)
    if root.name != _TRIAL_GLOB or "*" in str(root.parent):
        raise ConfigError(f"{where}: {spec!r}: only a final 'seed-*' may be a pattern (the "
                          "trials DIR/seed-N that `vheval train --seeds` writes)")
    found: list[tuple[int, Path]] = []
    for folder in root.parent.glob(_TRIAL_GLOB):
        tail = folder.name[len("seed-"):]
        if folder.is_dir() and tail.isascii() and tail.isdigit():
            found.append((int(tail), folder))
    if not found:
        raise ConfigError(f"{where}: {spec!r} matches no trial folder {root.parent}/seed-N",
                          hint="train them with `vheval train ... --seeds 0,1,2 --out "
                               f"{root.parent}` (paths are relative to the working directory)")
    out = []
    for n, folder in sorted(found):
        card = folder / "training_card.json"
        try:
            seed = json.loads(card.read_text(encoding="utf-8")).get("seed")
        except (OSError, json.JSONDecodeError, AttributeError):
            raise ConfigError(f"{where}: trial {folder} has no readable training_card.json",
                              hint="every trial folder is a checkpoint written by vheval "
                                   "train") from None
        if seed != n:
            raise ConfigError(f"{where}: trial folder {folder} holds a checkpoint trained with "
                              f"seed {seed!r}, not {n}", hint="rename the folder or retrain it")
        out.append(f"{name}={folder.as_posix()}")
    return tuple(out)


def expand_grid(spec: GridSpec, runs_dir: Path) -> list[RunConfig]:
    """One ``RunConfig`` per (sum, apm, objective, regime) and trial, output under ``runs_dir``.

    ``seed-*`` specs expand to their trials (:func:`expand_trials`); duplicates (same config
    hash) are expanded once.
    """
    from vheval.pipeline import RunConfig

    out: list[RunConfig] = []
    seen: set[str] = set()
    where = str(spec.path)
    combos = [values for sub in spec.axes
              for values in itertools.product(*(
                  [t for v in sub[k] for t in expand_trials(v, where)] if k in ("sum", "apm")
                  else sub[k] for k in _AXES))]
    for values in combos:
        # "auto" labels are left to the pipeline (the APM checkpoint's training card, or
        # none / n/a for baselines; see vheval.pipeline.labels)
        cell = {k: v for k, v in zip(_AXES, values, strict=True) if v != AUTO}
        cfg = RunConfig.from_mapping({**spec.shared, **cell}, source=str(spec.path))
        cfg = replace(cfg, output=runs_dir / cfg.auto_name(), name=None)
        if cfg.config_hash() not in seen:
            seen.add(cfg.config_hash())
            out.append(cfg)
    return out


class RunOutcome(Protocol):
    """What a runner returns (``vheval.pipeline.RunResult`` has these fields)."""

    @property
    def run_dir(self) -> Path: ...

    @property
    def n_new(self) -> int: ...


def _pipeline_run(config: RunConfig) -> RunOutcome:
    from vheval.pipeline import run

    return run(config)


def run_grid(
    grid: str | Path,
    out: str | Path,
    *,
    formats: Sequence[str] = FORMATS,
    runner: Callable[[RunConfig], RunOutcome] | None = None,
    backend: Backend | None = None,
    force: bool = False,
) -> GridResult:
    """Run or reuse every cell of ``grid``, then write the tables, HTML and manifest to ``out``.

    Args:
        runner: runs (or reuses) one config (default ``vheval.pipeline.run``); injected by
            tests.
        backend: runs every config at once (``vheval.pipeline.backends``, e.g. on Ray); the
            loop below then only collects its outcomes.
        force: write into an existing folder vheval did not write (``vheval.fileio.MARKER``).

    Raises:
        ConfigError: a bad grid or setting (before anything runs). Pipeline errors propagate.
    """
    spec = load_grid(grid)
    formats = parse_formats(formats)
    out = claim_output_dir(out, kind="report", force=force, inputs=[grid])
    runs_dir = spec.runs_dir or out / "runs"
    configs = expand_grid(spec, runs_dir)
    mark_output_dir(out, kind="report")  # (the CLI refused a folder vheval did not write)
    do_run = runner or _pipeline_run
    if backend is not None:
        do_run = _outcomes_of(backend, configs)
    cells = []
    from vheval.pipeline.progress import announce  # stderr status, terminal only

    for i, cfg in enumerate(configs, 1):
        announce(f"grid cell {i} of {len(configs)}: {cfg.name or cfg.run_dir().name}")
        outcome = do_run(cfg)
        cells.append(GridCell(cfg, outcome.run_dir, outcome.n_new == 0))
    report = write_report([c.run_dir for c in cells], out, formats=formats, title=spec.title)
    manifest = out / "grid_manifest.json"
    doc = {
        "schema_version": 1,
        "vheval": __version__,
        "grid": {"path": str(spec.path), "sha256": spec.digest, "name": spec.name,
                 "axes": [{k: list(v) for k, v in sub.items()} for sub in spec.axes],
                 "shared": {k: (list(v) if isinstance(v, tuple) else v)
                            for k, v in spec.shared.items()}},
        "cells": [{**{k: getattr(c.config, k) for k in _AXES},
                   "trial": trial_name(c.config.sum, c.config.apm)[2] or None,
                   "config_hash": c.config.config_hash(),
                   "run_dir": _rel(c.run_dir, out), "reused": c.reused} for c in cells],
        "files": [_rel(p, out) for p in report.files],
        "tables": list(report.tables),
        "skipped": [{"table": t, "reason": r} for t, r in report.skipped],
        "command": f"vheval tables --grid {spec.path} --out {out}",
    }
    write_text_atomic(manifest, json.dumps(doc, indent=2, default=str) + "\n")
    return GridResult(tuple(cells), report, manifest)


def _outcomes_of(backend: Backend, configs: Sequence[RunConfig]
                 ) -> Callable[[RunConfig], RunOutcome]:
    """Run every config on ``backend`` now; hand the outcomes out one config at a time."""
    outcomes = dict(zip((c.config_hash() for c in configs), backend.run_many(configs),
                        strict=True))
    return lambda cfg: outcomes[cfg.config_hash()]


def _rel(path: Path, base: Path) -> str:
    try:
        return str(path.resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)

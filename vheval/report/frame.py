"""Read run directories (or bare ``scores.json`` files) into one tidy pandas DataFrame.

The frame has one row per (config, env, split, seed, target, metric) with the columns
:data:`COLUMNS`; ``value`` is a fraction (tables multiply by 100) and ``NaN`` where the run
recorded ``null`` (metric unavailable, e.g. SPICE without CoreNLP). A cell that no run covers has
no row at all, so "unavailable" and "absent" stay distinguishable. See docs/design/report.md.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from vheval.errors import ConfigError, DataError
from vheval.jsonl import iter_jsonl
from vheval.jsonstrict import check_unique_keys
from vheval.seeds import SEED_LIMIT

__all__ = [
    "COLUMNS",
    "CONFIG_FIELDS",
    "SCHEMA_VERSION",
    "RunInfo",
    "RunSource",
    "group_runs",
    "iter_records",
    "load_frame",
    "read_items",
    "read_run_info",
    "read_scores",
    "resolve_source",
    "split_trial",
]

#: the run-directory schema this module reads (docs/design/interfaces.md, "Run directory")
SCHEMA_VERSION = 1

#: the fields of a run's config that identify a table configuration
CONFIG_FIELDS = ("sum", "apm", "objective", "regime")

#: tidy-frame columns, in order; ``run`` names the file a row came from. ``trial`` names the
#: training run of a configuration (``apm seed-1``; empty for a single, unnamed trial) and
#: ``seed`` is the *decoding* seed of the run.
COLUMNS = (
    "env", "sum", "apm", "objective", "regime", "trial", "split", "seed",
    "target", "metric", "value", "n", "run",
)

_ROW_KEYS = ("env", "seed", "split", "target", "metric", "value", "n")
_KEY_COLUMNS = ("sum", "apm", "objective", "regime", "trial", "env", "split", "seed", "target",
                "metric")
_TRIAL = re.compile(r"^(?P<head>[^=]+=.*?)[/\\]seed-(?P<n>\d+)[/\\]?$")


def split_trial(spec: str) -> tuple[str, str | None]:
    """A model spec -> (its configuration, its trial): ``bart=ck/il/seed-2`` ->
    ``("bart=ck/il/seed-*", "seed-2")``; a spec not ending in ``seed-N`` is its own single trial.

    ``vheval train ... --seeds 0,1,2 --out DIR`` writes the trials ``DIR/seed-N``, so runs of
    the same configuration with different training seeds pool into one table row.

    Example:
        >>> split_trial("bart=ckpt/apm-il/seed-2")
        ('bart=ckpt/apm-il/seed-*', 'seed-2')
        >>> split_trial("retrieval")
        ('retrieval', None)
    """
    m = _TRIAL.match(spec)
    if not m:
        return spec, None
    return f"{m.group('head')}/seed-*", f"seed-{int(m.group('n'))}"


def trial_name(sum_spec: str, apm_spec: str) -> tuple[str, str, str]:
    """(sum configuration, apm configuration, trial id) of a run's two model specs."""
    s_cfg, s_trial = split_trial(sum_spec)
    a_cfg, a_trial = split_trial(apm_spec)
    parts = [f"sum {s_trial}" if s_trial else "", f"apm {a_trial}" if a_trial else ""]
    return s_cfg, a_cfg, ", ".join(p for p in parts if p)


@dataclass(frozen=True, slots=True)
class RunInfo:
    """What a report must not mix silently: one run's benchmark, semantics and episode set."""

    path: str
    benchmark: str
    semantics: str
    episodes: str
    """Digest of the evaluated (episode id) set, from records.jsonl, else the scores' items,
    else the per-(env, split) episode counts of scores.json."""
    eval_set: str
    """``test`` / ``held-out`` / ``all`` (what the tables report on), ``unknown`` if unrecorded."""

    @property
    def key(self) -> tuple[str, str, str]:
        """Runs with the same key may share a table."""
        return (self.benchmark, self.semantics, self.episodes)


@dataclass(frozen=True, slots=True)
class RunSource:
    """Where one side of a report or comparison lives on disk."""

    scores: Path
    """The ``scores.json`` file."""
    records: Path | None
    """``records.jsonl`` next to it, or ``None`` when only scores were given / exist."""
    run_dir: Path | None
    """The run directory, or ``None`` for a bare ``scores.json`` argument."""


def resolve_source(path: str | Path) -> RunSource:
    """Turn a CLI argument (run dir or ``scores.json``) into a :class:`RunSource`.

    Raises:
        ConfigError: the path does not exist or is neither a run dir nor a JSON file.
    """
    p = Path(path)
    if p.is_dir():
        scores = p / "scores.json"
        if not scores.is_file():
            raise ConfigError(
                f"{p}: expected a run directory holding scores.json, found none",
                hint="pass a directory written by `vheval run`, or its scores.json",
            )
        records = p / "records.jsonl"
        return RunSource(scores, records if records.is_file() else None, p)
    if p.is_file():
        if p.suffix != ".json":
            raise ConfigError(f"{p}: expected a run directory or a scores.json, got a {p.suffix} file")
        return RunSource(p, None, None)
    raise ConfigError(f"{p}: no such run directory or scores.json")


def _load_json(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8-sig")  # -sig: a leading BOM is not content
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror}", path=path) from None
    except UnicodeDecodeError as exc:
        raise DataError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", path=path) from None
    try:
        obj = json.loads(text)
        check_unique_keys(text, obj, path=path)
        return obj
    except RecursionError:
        raise DataError("JSON nested too deeply to read", path=path) from None
    except json.JSONDecodeError as exc:
        raise DataError(f"invalid JSON ({exc.msg}, column {exc.colno})", path=path,
                        line=exc.lineno) from None


def _check_version(obj: Any, path: Path, line: int | None = None) -> None:
    if not isinstance(obj, dict):
        raise DataError(f"expected a JSON object, got {type(obj).__name__}", path=path, line=line)
    version = obj.get("schema_version")
    if version != SCHEMA_VERSION:
        raise DataError(
            f"expected schema_version {SCHEMA_VERSION}, got {version!r}",
            path=path, line=line,
            hint="regenerate the run with this vheval version (`vheval run`)",
        )


def _text(config: dict[str, Any], key: str, path: Path, default: str | None = None) -> str:
    value = config.get(key, default)
    if not isinstance(value, str) or not value:
        raise DataError(f"config.{key}: expected a non-empty string, got {value!r}", path=path)
    return value


def read_scores(path: str | Path) -> pd.DataFrame:
    """Read one ``scores.json`` into tidy rows (columns :data:`COLUMNS`).

    Raises:
        DataError: the file is unreadable, has another ``schema_version``, or a row is malformed
            (the message names the file and the row index).
    """
    path = Path(path)
    obj = _load_json(path)
    _check_version(obj, path)
    config = obj.get("config")
    if not isinstance(config, dict):
        raise DataError("expected a 'config' object", path=path)
    sum_cfg, apm_cfg, trial = trial_name(_text(config, "sum", path), _text(config, "apm", path))
    ident = {
        "sum": sum_cfg,
        "apm": apm_cfg,
        "objective": _text(config, "objective", path, "none"),
        "regime": _text(config, "regime", path, "none"),
        "trial": trial,
    }
    rows = obj.get("rows")
    if not isinstance(rows, list):
        raise DataError("expected a 'rows' list", path=path)
    if not rows:
        raise DataError("the 'rows' list is empty: a scored run has at least one row",
                        path=path, hint="rerun the run (`vheval run` with the same settings) to "
                        "rescore it")
    run = str(path.parent.name if path.name == "scores.json" else path)
    out: dict[str, list[Any]] = {c: [] for c in COLUMNS}
    for i, row in enumerate(rows):
        _check_row(row, i, path)
        value = row["value"]
        out["env"].append(str(row["env"]))
        out["split"].append(row["split"])
        out["seed"].append(int(row["seed"]))
        out["target"].append(row["target"])
        out["metric"].append(row["metric"])
        out["value"].append(math.nan if value is None else float(value))
        out["n"].append(int(row["n"]))
        for key, val in ident.items():
            out[key].append(val)
        out["run"].append(run)
    frame = _typed(pd.DataFrame(out, columns=list(COLUMNS)))
    scope = obj.get("cider_scope")
    frame.attrs["cider_scope"] = scope if isinstance(scope, str) else None
    return frame


def _check_row(row: Any, i: int, path: Path) -> None:
    where = f"rows[{i}]"
    if not isinstance(row, dict):
        raise DataError(f"{where}: expected an object, got {type(row).__name__}", path=path)
    missing = [k for k in _ROW_KEYS if k not in row]
    if missing:
        raise DataError(f"{where}: missing key(s) {', '.join(missing)}", path=path)
    for key in ("env", "split", "target", "metric"):
        if not isinstance(row[key], str) or not row[key]:
            raise DataError(f"{where}.{key}: expected a non-empty string, got {row[key]!r}",
                            path=path)
    for key in ("seed", "n"):
        if not isinstance(row[key], int) or isinstance(row[key], bool):
            raise DataError(f"{where}.{key}: expected an integer, got {row[key]!r}", path=path)
        if not 0 <= row[key] < SEED_LIMIT:
            raise DataError(f"{where}.{key}: expected 0 <= {key} < 2**32, got {row[key]!r}",
                            path=path)
    value = row["value"]
    if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)
                              or not math.isfinite(value)):
        raise DataError(f"{where}.value: expected a finite number or null, got {value!r}",
                        path=path)


def _typed(frame: pd.DataFrame) -> pd.DataFrame:
    frame = frame.astype({"seed": "int64", "n": "int64", "value": "float64"})
    return frame


def read_items(path: str | Path) -> dict[tuple[str, str], dict[tuple[str, int], float]]:
    """Sentence-level text scores of a ``scores.json`` (its optional ``items`` list).

    Returns ``(target, metric) -> {(episode_id, seed): value}``; empty when the file has none.

    Raises:
        DataError: an item is malformed (names the file and the index).
    """
    path = Path(path)
    obj = _load_json(path)
    _check_version(obj, path)
    raw = obj.get("items") or []
    if not isinstance(raw, list):
        raise DataError("expected 'items' to be a list", path=path)
    out: dict[tuple[str, str], dict[tuple[str, int], float]] = {}
    for i, item in enumerate(raw):
        if not (isinstance(item, dict) and isinstance(item.get("target"), str)
                and isinstance(item.get("metric"), str) and isinstance(item.get("seed"), int)
                and isinstance(item.get("value"), int | float)
                and not isinstance(item.get("value"), bool) and "episode_id" in item):
            raise DataError(f"items[{i}]: expected episode_id, seed, target, metric and a "
                            f"numeric value, got {item!r}"[:300], path=path)
        key = (item["target"], item["metric"])
        out.setdefault(key, {})[(str(item["episode_id"]), item["seed"])] = float(item["value"])
    return out


def iter_records(path: str | Path) -> Iterator[dict[str, Any]]:
    """Stream ``records.jsonl`` objects, checking each line's ``schema_version`` and the record
    itself with the one run-directory validator (``vheval.pipeline.records``): unique
    ``(episode, seed)``, finite in-range values, and, next to a complete run's manifest, exactly
    the episodes it scored.

    Raises:
        DataError: a line is not JSON, has another schema version or fails the validator
            (names file and line).
    """
    from vheval.pipeline.records import check_records

    path = Path(path)
    manifest_path = path.parent / "manifest.json"
    manifest = _load_json(manifest_path) if manifest_path.is_file() else None

    def versioned() -> Iterator[tuple[int, dict[str, Any]]]:
        for lineno, obj in iter_jsonl(path, what="records"):
            _check_version(obj, path, lineno)
            yield lineno, obj

    yield from check_records(versioned(), path,
                             manifest if isinstance(manifest, dict) else None)


def read_run_info(path: str | Path) -> RunInfo:
    """Benchmark, semantics profile, episode set and eval set of one run dir / scores.json.

    The manifest (a run dir's ``manifest.json``) is preferred for the settings; a bare
    scores.json gives what its ``config`` records (``unknown`` where it is silent).

    Raises:
        ConfigError, DataError: as :func:`resolve_source` / a malformed file.
    """
    source = resolve_source(path)
    obj = _load_json(source.scores)
    _check_version(obj, source.scores)
    config = obj.get("config") if isinstance(obj.get("config"), dict) else {}
    settings: dict[str, Any] = dict(config)
    if source.run_dir is not None and (source.run_dir / "manifest.json").is_file():
        manifest = _load_json(source.run_dir / "manifest.json")
        if isinstance(manifest, dict) and isinstance(manifest.get("config"), dict):
            settings = {**manifest["config"], **config}
    ids: list[str] = []
    if source.records is not None:
        ids = sorted({str(r["episode_id"]) for r in iter_records(source.records)})
    if not ids:
        items = obj.get("items") if isinstance(obj.get("items"), list) else []
        ids = sorted({str(i.get("episode_id")) for i in items if isinstance(i, dict)})
    if not ids:
        rows = obj.get("rows") if isinstance(obj.get("rows"), list) else []
        ids = sorted({f"{r.get('env')}|{r.get('split')}|n={r.get('n')}" for r in rows
                      if isinstance(r, dict)})
    digest = hashlib.sha256("\n".join(ids).encode("utf-8")).hexdigest()[:12]
    return RunInfo(str(source.run_dir or source.scores), str(settings.get("benchmark", "unknown")),
                   str(settings.get("semantics", "unknown")), f"{len(ids)} episodes #{digest}",
                   str(settings.get("eval_set", "unknown")))


def group_runs(paths: Sequence[str | Path]) -> list[tuple[RunInfo, list[str | Path]]]:
    """Runs grouped by (benchmark, semantics, episode set), in first-seen order."""
    groups: dict[tuple[str, str, str], tuple[RunInfo, list[str | Path]]] = {}
    for p in paths:
        info = read_run_info(p)
        groups.setdefault(info.key, (info, []))[1].append(p)
    return list(groups.values())


def _check_one_group(paths: Sequence[str | Path]) -> list[RunInfo]:
    infos = [read_run_info(p) for p in paths]
    keys = {i.key for i in infos}
    if len(keys) > 1:
        what = [name for name, k in (("benchmarks", 0), ("semantics profiles", 1),
                                     ("episode sets", 2)) if len({i.key[k] for i in infos}) > 1]
        listing = "; ".join(f"{i.path}: {i.benchmark}, {i.semantics}, {i.episodes}"
                            for i in infos)
        raise ConfigError(
            f"these runs are on different {' and '.join(what)} and would be pooled into the "
            f"same table rows: {listing}"[:2000],
            hint="report each benchmark separately, or pass --separate to give each "
                 "(benchmark, semantics, episode set) its own tables")
    return infos


def load_frame(paths: Sequence[str | Path]) -> pd.DataFrame:
    """Read many run dirs / ``scores.json`` files into one tidy frame.

    ``frame.attrs``: ``cider_scope``, ``eval_sets`` (what the runs evaluated) and ``benchmark``.

    Raises:
        ConfigError: no paths, a path is neither a run dir nor a scores file, or the runs are
            on different benchmarks / semantics profiles / episode sets (names the runs).
        DataError: a file is malformed, or two files hold the same cell (names both).
    """
    if not paths:
        raise ConfigError("expected at least one run directory or scores.json")
    infos = _check_one_group(paths)
    sources = [resolve_source(p) for p in paths]
    frames = [read_scores(s.scores) for s in sources]
    for frame, source in zip(frames, sources, strict=True):
        frame["run"] = str(source.run_dir or source.scores)
    frame = pd.concat(frames, ignore_index=True)
    dup = frame.duplicated(list(_KEY_COLUMNS), keep=False)
    if dup.any():
        clash = frame.loc[dup]
        first = clash.iloc[0]
        files = sorted(set(clash.loc[(clash[list(_KEY_COLUMNS)] == first[list(_KEY_COLUMNS)])
                                     .all(axis=1), "run"]))
        cell = ", ".join(f"{k}={first[k]}" for k in _KEY_COLUMNS)
        raise DataError(
            f"the same cell ({cell}) appears more than once in: {', '.join(files)}",
            path=files[0],
            hint="pass each configuration, trial and decoding seed once (trials of one "
                 "configuration are checkpoints DIR/seed-N, as `vheval train --seeds` writes)",
        )
    frame = _typed(frame)
    scopes = sorted({f.attrs["cider_scope"] for f in frames if f.attrs.get("cider_scope")})
    frame.attrs["cider_scope"] = ", ".join(scopes) if scopes else None
    frame.attrs["eval_sets"] = sorted({i.eval_set for i in infos})
    frame.attrs["benchmark"] = infos[0].benchmark
    return frame

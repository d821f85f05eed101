"""The run directory: ``manifest.json``, append-only ``records.jsonl``, ``scores.json``.

Records are appended one line at a time and fsync'd, so a killed run loses at most the line being
written. Reopening a directory reads the finished ``(episode_id, seed)`` pairs back, cutting a torn
last line, so a rerun of the same command skips them. A lock file keeps two processes from writing
one directory at once.
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any, Self

from vheval.errors import ConfigError, DataError
from vheval.fileio import atomic_output, open_append, open_lock

__all__ = ["SCHEMA_VERSION", "RecordKey", "RunDir", "read_numbered_records", "read_records",
           "write_json_atomic"]

SCHEMA_VERSION = 1
RecordKey = tuple[str, int]
_log = logging.getLogger(__name__)


def write_json_atomic(path: Path, obj: Any) -> None:
    """Write JSON through a temp file + rename, so readers never see half a file."""
    with atomic_output(path, "w") as fh:
        json.dump(obj, fh, indent=2, ensure_ascii=False, sort_keys=False)
        fh.write("\n")


def read_records(path: Path, *, repair: bool = False) -> list[dict[str, Any]]:
    """Parse ``records.jsonl``; a torn or corrupt *last* line is dropped (cut when ``repair``).

    Raises:
        DataError: a line other than the last is not a JSON object (named with its number).
    """
    return [rec for _, rec in read_numbered_records(path, repair=repair)]


def read_numbered_records(path: Path, *, repair: bool = False) -> list[tuple[int, dict[str, Any]]]:
    """:func:`read_records` with each record's 1-based line number (for the validator)."""
    if not path.exists():
        return []
    data = path.read_bytes()
    # every record is written as one ``line + "\n"``: bytes after the last newline are torn
    body_end = data.rfind(b"\n") + 1
    lines = data[:body_end].split(b"\n")[:-1]
    keep_end = body_end
    records: list[tuple[int, dict[str, Any]]] = []
    offset = 0
    for number, raw in enumerate(lines, start=1):
        obj = _parse_line(raw) if raw.strip() else {}
        if obj is None:
            if number == len(lines):  # a corrupt last line: drop it like a torn one
                keep_end = offset
                break
            raise DataError(
                "not a JSON object (records.jsonl lines are written by vheval run)",
                path=path, line=number,
                hint="restore the file or start the run in a new --output directory",
            )
        if obj:
            records.append((number, obj))
        offset += len(raw) + 1
    if keep_end < len(data):
        _log.warning("%s: dropping a torn last record (%d bytes)", path, len(data) - keep_end)
        if repair:
            with open(path, "r+b") as fh:
                fh.truncate(keep_end)
                fh.flush()
                os.fsync(fh.fileno())
    return records


def _parse_line(raw: bytes) -> dict[str, Any] | None:
    try:
        obj = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    return obj if isinstance(obj, dict) else None


class RunDir:
    """An open, locked run directory.

    Args:
        path: the directory (created).
        config_hash: the run's identity hash; a directory holding another run's records is refused.

    Raises:
        ConfigError: another process holds the directory, it holds a different run, or files a
            run would overwrite (``scores.json``, ``records.jsonl``, ``observations/``) without
            a vheval manifest (a user's files are never overwritten).
    """

    def __init__(self, path: Path, config_hash: str) -> None:
        self.path = path
        self.config_hash = config_hash
        self._records: IO[bytes] | None = None
        self._lock: IO[bytes] | None = None
        if path.exists() and not path.is_dir():
            raise ConfigError(f"the run directory {path} is a file",
                              hint="choose another --output directory")
        self._check_identity()  # before creating anything in a user's folder
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"cannot create the run directory {path}: {exc}") from None
        # O_NOFOLLOW, never truncated, a regular file only (a planted link is refused)
        self._lock = os.fdopen(open_lock(path / ".lock"), "rb")
        try:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            self._lock = None
            raise ConfigError(
                f"another vheval run is writing {path}",
                hint="wait for it to finish, or choose another --output directory",
            ) from None
        try:
            self._check_identity()  # again, under the lock: another run may have just written
        except ConfigError:
            self.close()
            raise

    @property
    def manifest_path(self) -> Path:
        return self.path / "manifest.json"

    @property
    def records_path(self) -> Path:
        return self.path / "records.jsonl"

    @property
    def scores_path(self) -> Path:
        return self.path / "scores.json"

    @property
    def observations_dir(self) -> Path:
        return self.path / "observations"

    def _foreign(self) -> list[str]:
        """Files a run would write or overwrite that are already there (no manifest)."""
        found = []
        if self.records_path.exists() and (not self.records_path.is_file()
                                           or self.records_path.stat().st_size > 0):
            found.append("records.jsonl")
        if self.scores_path.exists() or self.scores_path.is_symlink():
            found.append("scores.json")
        obs = self.observations_dir
        if obs.is_symlink() or obs.exists() and (not obs.is_dir() or any(obs.iterdir())):
            found.append("observations/")
        return found

    def _check_identity(self) -> None:
        old = self.read_manifest()
        if old is None:
            # a run dir with shards/ is a distributed run not yet assembled: its shards carry
            # their config hash, checked when they are gathered
            foreign = [] if (self.path / "shards").is_dir() else self._foreign()
            if foreign:
                raise ConfigError(
                    f"{self.path} holds {', '.join(foreign)} without a vheval manifest.json; "
                    "a run would overwrite or mix with them",
                    hint="choose another --output directory (or move those files away)",
                )
            return
        if "config_hash" not in old:
            raise ConfigError(
                f"{self.manifest_path} is not a vheval run manifest (no config_hash); a run "
                "would overwrite it",
                hint="choose another --output directory (or move that file away)",
            )
        if old.get("config_hash") != self.config_hash:
            raise ConfigError(
                f"{self.path} holds a run with different settings "
                f"(config hash {old.get('config_hash')} vs {self.config_hash})",
                hint="use another --output directory, or delete that one to start over",
            )

    def read_manifest(self) -> dict[str, Any] | None:
        """The manifest, None when there is none.

        Raises:
            ConfigError: it is not valid JSON, or not a JSON object.
        """
        if not self.manifest_path.exists():
            return None
        try:
            obj = json.loads(self.manifest_path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(
                f"{self.manifest_path} is not valid JSON: {exc}",
                hint="choose another --output directory or delete that one",
            ) from None
        if not isinstance(obj, dict):
            raise ConfigError(f"{self.manifest_path} is not a vheval run manifest (not a JSON "
                              "object); a run would overwrite it",
                              hint="choose another --output directory (or move that file away)")
        return obj

    def finished(self) -> dict[RecordKey, dict[str, Any]]:
        """Records already written, by ``(episode_id, seed)``; repairs a torn tail.

        Raises:
            DataError: a record fails the run-directory validator (``vheval.pipeline.records``:
                a duplicate pair, a value out of range), naming the line.
        """
        from vheval.pipeline.records import check_records

        lines = read_numbered_records(self.records_path, repair=True)
        return {(str(rec["episode_id"]), rec["seed"]): rec
                for rec in check_records(lines, self.records_path)}

    def append(self, record: dict[str, Any]) -> None:
        """Append one record as one line and fsync it (durable before the next episode)."""
        if self._records is None:
            self._records = open_append(self.records_path)  # held until close(); no links
        line = json.dumps(record, ensure_ascii=False, separators=(",", ":")).encode("utf-8")
        self._records.write(line + b"\n")
        self._records.flush()
        os.fsync(self._records.fileno())

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        write_json_atomic(self.manifest_path, manifest)

    def write_scores(self, scores: dict[str, Any]) -> None:
        write_json_atomic(self.scores_path, scores)

    def close(self) -> None:
        if self._records is not None:
            self._records.close()
            self._records = None
        if self._lock is not None:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.finished().values())

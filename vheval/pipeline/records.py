"""The one validator of a run directory's ``records.jsonl``, used by every reader of one.

``vheval report``, ``compare`` and ``tables`` (through ``vheval.report.frame``) and ``vheval run``
on resume (``RunDir.finished``) read records through :func:`check_records`, so a file that one
command refuses no other command pools: a record is one ``(episode_id, seed)`` pair, once; its
execution values are finite and in range; and a complete run's records are exactly the
episodes its manifest says it scored (``n_records`` and, since it is written, the digest of the
``(episode, seed)`` set). Any mismatch is a :class:`DataError` naming the file and the line.
Why: five duplicated lines or one ``exec_rate`` of 50 silently moved a compared mean by tens
of points (issue 22, item 6).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from vheval.errors import DataError
from vheval.seeds import SEED_LIMIT

__all__ = ["RANGES", "check_record", "check_records", "episode_set_digest"]

#: per-record fields and their closed range (``None`` is allowed where the field may be null)
RANGES: Mapping[str, tuple[float, float, bool]] = {
    # field: (low, high, may be null)
    "exec_rate": (0.0, 1.0, False),
    "gcr": (0.0, 1.0, True),
}
#: fields that are ``true``/``false`` (or null where marked)
BOOLEANS: Mapping[str, bool] = {"executable": False, "success": True,
                                "goal_held_initially": True, "seen_in_training": True}
_FIX = "restore the file, or rerun it (`vheval run` with the same settings) in a new --output"


def episode_set_digest(pairs: Iterable[tuple[str, int]]) -> str:
    """``sha256:`` over the sorted ``(episode_id, seed)`` pairs (what the manifest records)."""
    blob = "\n".join(f"{e}\t{s}" for e, s in sorted(set(pairs)))
    return "sha256:" + hashlib.sha256(blob.encode("utf-8", "surrogatepass")).hexdigest()


def _bad(path: Path, line: int, message: str) -> DataError:
    return DataError(message, path=path, line=line, hint=_FIX)


def check_record(rec: Any, path: Path, line: int) -> tuple[str, int]:
    """Check one record's identity and values; returns its ``(episode_id, seed)`` key.

    Raises:
        DataError: not an object, a missing or mistyped ``episode_id``/``env_id``/``seed``, a
            value out of range, or a number that is not finite (names the file and line).
    """
    if not isinstance(rec, dict):
        raise _bad(path, line, f"a record must be a JSON object, got {type(rec).__name__}")
    for key in ("episode_id", "env_id", "seed"):
        if key not in rec:
            raise _bad(path, line, f"record is missing {key!r}")
    episode, seed = rec["episode_id"], rec["seed"]
    if type(episode) is not str and type(episode) is not int:
        raise _bad(path, line, f"record episode_id must be a string or integer, got {episode!r:.60}")
    if type(rec["env_id"]) is not str:
        raise _bad(path, line, f"record env_id must be a string, got {rec['env_id']!r:.60}")
    if type(seed) is not int or not 0 <= seed < SEED_LIMIT:
        raise _bad(path, line, f"record seed must be an integer with 0 <= seed < 2**32, got "
                               f"{seed!r:.40}")
    for key, value in rec.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise _bad(path, line, f"record {key} is {value} (not a finite number)")
    for key, (low, high, nullable) in RANGES.items():
        value = rec.get(key)
        if value is None and (nullable or key not in rec):
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not low <= value <= high:
            raise _bad(path, line, f"record {key} must be a number in [{low:g}, {high:g}]"
                                   f"{' or null' if nullable else ''}, got {value!r:.40}")
    for key, nullable in BOOLEANS.items():
        if key in rec and not (isinstance(rec[key], bool) or nullable and rec[key] is None):
            raise _bad(path, line, f"record {key} must be true or false"
                                   f"{' or null' if nullable else ''}, got {rec[key]!r:.40}")
    step = rec.get("first_failed_step")
    if step is not None and (type(step) is not int or step < 0):
        raise _bad(path, line, f"record first_failed_step must be a step index >= 0 or null, "
                               f"got {step!r:.40}")
    return str(episode), seed


def check_records(lines: Iterable[tuple[int, Any]], path: str | Path,
                  manifest: Mapping[str, Any] | None = None) -> Iterator[dict[str, Any]]:
    """Validate the ``(line number, record)`` pairs of one ``records.jsonl``, yielding each
    record once it is checked; the set check runs after the last one (consume it all).

    Args:
        lines: the parsed lines (blank lines already skipped), in file order.
        path: the file, for messages.
        manifest: the run's ``manifest.json``; when it says the run is ``complete``, the records
            must be exactly the ``(episode, seed)`` pairs it scored (``n_records``, and
            ``episodes_digest`` where recorded). ``None``: no set check (a run resuming).

    Raises:
        DataError: a bad record (:func:`check_record`), an ``(episode, seed)`` pair recorded
            twice (names both lines), or records that are not the manifest's episode set.
    """
    path = Path(path)
    seen: dict[tuple[str, int], int] = {}
    for line, rec in lines:
        key = check_record(rec, path, line)
        if key in seen:
            raise _bad(path, line, f"episode {key[0]!r} seed {key[1]} is recorded twice (lines "
                                   f"{seen[key]} and {line}); a run records each (episode, "
                                   "seed) once, so every mean over these records would be wrong")
        seen[key] = line
        yield rec
    if manifest is not None and manifest.get("status") == "complete":
        _check_manifest_set(seen, path, manifest)


def _check_manifest_set(seen: Mapping[tuple[str, int], int], path: Path,
                        manifest: Mapping[str, Any]) -> None:
    last = max(seen.values(), default=0)
    expected = manifest.get("n_records")
    if type(expected) is int and expected != len(seen):
        raise _bad(path, last, f"holds {len(seen)} record(s) but its manifest.json says the run "
                               f"scored {expected}: records were added or removed after the run")
    digest = manifest.get("episodes_digest")
    if isinstance(digest, str) and digest != episode_set_digest(seen):
        raise _bad(path, last, "its (episode, seed) pairs are not the ones its manifest.json "
                               "says the run scored (episodes_digest differs): records were "
                               "replaced after the run")

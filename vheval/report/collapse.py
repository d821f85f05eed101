"""Collapsed configurations: an APM that emits (nearly) one program for every episode.

Such a model can still score a high execution rate (one short program that always runs), so a
"best" mark on it would mislead. Detected from the run's ``records.jsonl``: per run (trial) and
decoding seed, the number of distinct predicted programs (whitespace-normalised) over the
episodes. A run is **collapsed** when, at its most varied seed, ``distinct <= max(1,
episodes // 10)`` (every program shared by ten episodes on average) with at least
:data:`MIN_EPISODES` episodes; a configuration is flagged when any of its trials is.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from vheval.report.frame import CONFIG_FIELDS, iter_records

__all__ = ["COLLAPSE_RULE", "MIN_EPISODES", "Collapse", "detect_collapse", "is_collapsed",
           "program_diversity"]

#: fewer episodes than this never count as collapsed (one program over 3 episodes may be right)
MIN_EPISODES = 5
#: the rule as the notes print it
COLLAPSE_RULE = (f"collapsed = at most max(1, episodes/10) distinct predicted programs over the "
                 f"evaluated episodes (at least {MIN_EPISODES}) in some trial, at every decoding "
                 "seed: one program shared by ten or more episodes on average")


@dataclass(frozen=True, slots=True)
class Collapse:
    """A flagged configuration: the most distinct programs of its collapsed trials."""

    distinct: int
    episodes: int
    collapsed_trials: int
    trials: int

    @property
    def label(self) -> str:
        """``collapsed: 1 distinct program over 12 episodes`` (``in 2 of 3 trials``)."""
        some = ("" if self.collapsed_trials == self.trials
                else f" in {self.collapsed_trials} of {self.trials} trials")
        noun = "program" if self.distinct == 1 else "programs"
        return f"collapsed{some}: {self.distinct} distinct {noun} over {self.episodes} episodes"


def is_collapsed(distinct: int, episodes: int) -> bool:
    """The rule of the module docstring."""
    return episodes >= MIN_EPISODES and distinct <= max(1, episodes // 10)


def _norm(program: Any) -> str:
    lines = str(program or "").splitlines()
    return "\n".join(" ".join(line.split()) for line in lines if line.strip())


def program_diversity(records: Iterable[Mapping[str, Any]]) -> tuple[int, int]:
    """``(distinct, episodes)``: the most distinct predicted programs at any decoding seed, and
    the number of episodes."""
    by_seed: dict[int, set[str]] = {}
    episodes: set[str] = set()
    for rec in records:
        episodes.add(str(rec["episode_id"]))
        by_seed.setdefault(int(rec["seed"]), set()).add(_norm(rec.get("predicted_program")))
    return max((len(p) for p in by_seed.values()), default=0), len(episodes)


def detect_collapse(frame: pd.DataFrame) -> tuple[dict[tuple[str, ...], Collapse], int]:
    """Flagged configurations (keyed by :data:`CONFIG_FIELDS` values) and how many runs of the
    frame had no records to check (reading is streaming: nothing is kept but the programs)."""
    runs = frame[[*CONFIG_FIELDS, "run"]].drop_duplicates()
    per_config: dict[tuple[str, ...], list[tuple[int, int]]] = {}
    unchecked = 0
    for row in runs.itertuples(index=False):
        key = tuple(str(getattr(row, f)) for f in CONFIG_FIELDS)
        records = Path(str(row.run)) / "records.jsonl"
        if not records.is_file():
            unchecked += 1
            continue
        per_config.setdefault(key, []).append(program_diversity(iter_records(records)))
    out: dict[tuple[str, ...], Collapse] = {}
    for key, trials in per_config.items():
        bad = [(d, e) for d, e in trials if is_collapsed(d, e)]
        if bad:
            out[key] = Collapse(max(d for d, _ in bad), max(e for _, e in bad), len(bad),
                                len(trials))
    return out, unchecked

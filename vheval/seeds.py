"""The bounds every seed obeys: ``0 <= seed < 2**32`` (numpy's and torch's seeding range), and at
most :data:`MAX_SEEDS` seeds per run. A seed outside them is a ``ConfigError`` (exit 2) before any
work, never a run that later breaks ``report`` or ``compare``.
"""

from __future__ import annotations

from collections.abc import Sequence

from vheval.errors import ConfigError

__all__ = ["MAX_SEEDS", "SEED_LIMIT", "check_seed", "check_seeds"]

#: seeds are below this (32-bit)
SEED_LIMIT = 2**32
#: the most seeds one run may take (each is a full pass over the selected episodes)
MAX_SEEDS = 1000


def check_seed(seed: int, what: str = "seed") -> int:
    """``seed`` when ``0 <= seed < 2**32``.

    Raises:
        ConfigError: a negative, too large or non-integer seed.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT:
        raise ConfigError(f"{what} must be an integer with 0 <= {what} < 2**32, got {seed!r}")
    return seed


def check_seeds(seeds: Sequence[int]) -> tuple[int, ...]:
    """``seeds`` when each is valid, they are distinct and at most :data:`MAX_SEEDS`.

    Raises:
        ConfigError: an empty, too long or repeating list, or a bad seed.
    """
    if not seeds:
        raise ConfigError("seeds must name at least one seed, got an empty list")
    if len(seeds) > MAX_SEEDS:
        raise ConfigError(f"at most {MAX_SEEDS} seeds per run, got {len(seeds)}",
                          hint="split the seeds over several runs")
    for seed in seeds:
        check_seed(seed)
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"seeds must be distinct, got {list(seeds)[:20]}")
    return tuple(seeds)

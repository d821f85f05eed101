"""Short display labels for the HTML report (the full label stays on hover).

A configuration label names each model with its checkpoint (``bart (apm-bart-il-trials) /
imitation``); at 1280 px that pushes every number off screen. The short form drops the
checkpoint after a model name (``bart / imitation``) wherever that keeps the labels of one table
or chart distinct; a label whose short form would collide with another's keeps its full text.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

__all__ = ["short_labels"]

#: a label segment that is a model label: ``name (checkpoint tail)`` plus an optional role mark
_MODEL = re.compile(r"^(?P<name>[\w.+-]+) \([^()]*\)(?P<rest>(?: \[[a-z]+\])?)$")


def _strip(seg: str) -> str:
    m = _MODEL.match(seg)
    return m.group("name") + m.group("rest") if m else seg


def short_labels(labels: Iterable[str]) -> dict[str, str]:
    """Full label -> short label: segment by segment (``" / "``), a model's checkpoint is
    dropped where the labels all stay distinct without it.

    Example:
        >>> short = short_labels(["blip (sum-a) / bart (il)", "blip (sum-b) / bart (il)"])
        >>> list(short.values())
        ['blip (sum-a) / bart', 'blip (sum-b) / bart']
    """
    full = list(dict.fromkeys(labels))
    segs = [lab.split(" / ") for lab in full]
    for pos in range(max((len(s) for s in segs), default=0)):
        trial = [s[:pos] + [_strip(s[pos])] + s[pos + 1:] if pos < len(s) else s for s in segs]
        if len({" / ".join(s) for s in trial}) == len(full):
            segs = trial
    return {lab: " / ".join(s) for lab, s in zip(full, segs, strict=True)}

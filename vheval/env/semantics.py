"""The two executor profiles as parameters of one implementation.

``vh-dataset``: VirtualHome's evolving-graph executor at commit 9b3b750f (2019), the code that
generated the program dataset. ``vh-current``: VirtualHome 2.3 (HEAD 58970fd8) with its four crash
fixes, equal to the Embodied Agent Interface's fork. Each flag is one documented difference
(H1..H7 of EXECUTOR_SEMANTICS.md, section 7).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final, Literal, cast

from vheval.errors import ConfigError

__all__ = ["DEFAULT_ID_MODE", "DEFAULT_SEMANTICS", "ID_MODES", "PROFILES", "IdMode", "Semantics",
           "check_id_mode", "get_semantics"]


@dataclass(frozen=True, slots=True)
class Semantics:
    """One executor profile."""

    name: str
    """Profile name (``vh-dataset`` / ``vh-current``)."""
    binding: bool
    """H1: non-movement verbs resolve arguments only through (name, id) pairs bound by an
    earlier WALK/RUN/FIND (2019); False: every verb resolves ids directly."""
    walk_current: bool
    """H2: WALK closeness of the current code (no CLOSE to rooms; contents of CAN_OPEN targets
    and the target's supports become CLOSE; no CLOSE to objects ON a SURFACES target)."""
    regrab_refused: bool
    """H3: GRAB fails "already grabbed" when a grab origin is recorded, and clears the object's
    HOLDS edges first."""
    doors: bool
    """H4 (inverse): the 2019 door path check is active."""
    room_climbs: bool
    """H5: room(N) follows a single INSIDE chain through containers."""
    putobjback_lenient: bool
    """H7: a PUTOBJBACK whose put check fails succeeds with the state unchanged."""
    character_lowest_id: bool = False
    """H8: with several ``character`` nodes, the acting one is the lowest id (2019: the first in
    file order)."""
    sets_deep_copied: bool = False
    """Set order: each step's ``change_state`` deep-copies the stored edge sets (current code);
    False: states share them (2019's shallow copy)."""
    open_checked_twice: bool = False
    """Set order: OPEN/CLOSE run their checks (reads) twice when they pass (current code's
    ``if not check ... elif check``)."""
    sets_read_each_step: bool = False
    """Set order: ``execute`` reads every edge before each step (2019's ``to_dict`` snapshot
    with ``w_graph_list=True``, as ``check_programs`` ran it)."""


PROFILES: Final[Mapping[str, Semantics]] = MappingProxyType({
    "vh-dataset": Semantics("vh-dataset", binding=True, walk_current=False,
                            regrab_refused=False, doors=True, room_climbs=False,
                            putobjback_lenient=False, sets_read_each_step=True),
    "vh-current": Semantics("vh-current", binding=False, walk_current=True,
                            regrab_refused=True, doors=False, room_climbs=True,
                            putobjback_lenient=True, character_lowest_id=True,
                            sets_deep_copied=True, open_checked_twice=True),
})
"""The named profiles."""

DEFAULT_SEMANTICS: Final = "vh-dataset"


def get_semantics(semantics: str | Semantics) -> Semantics:
    """Look a profile up by name (or pass one through); raises ConfigError for unknown names."""
    if isinstance(semantics, Semantics):
        return semantics
    try:
        return PROFILES[semantics]
    except KeyError:
        raise ConfigError(
            f"unknown semantics {semantics!r}; expected one of {', '.join(PROFILES)}"
        ) from None


IdMode = Literal["node", "class"]
"""How a bare ``(N)`` script id is read (``(script.graph)`` always keeps its graph id).

``node``: N is the graph node id, as both reference executors read it (EXECUTOR_SEMANTICS.md
section 2, "(1) is taken to be node 1"; EAI writes every id this way). ``class``: N is an
instance number of ``<name>``, grounded by class (model outputs such as ``[WALK] <kitchen> (1)``);
a vheval choice the reference does not make, so it is always named explicitly."""

ID_MODES: Final[tuple[str, ...]] = ("node", "class")
"""The id modes, the reference's reading first."""

DEFAULT_ID_MODE: Final = "node"
"""``vheval execute`` / ``check`` default: the reference executors' reading."""


def check_id_mode(id_mode: str) -> IdMode:
    """Validate an id mode name; raises ConfigError naming the choices."""
    if id_mode not in ID_MODES:
        raise ConfigError(f"unknown id mode {id_mode!r}; expected one of {', '.join(ID_MODES)}",
                          hint="node: (N) is graph node N (the reference); class: the N-th "
                               "<name> of the scene, grounded by class")
    return cast(IdMode, id_mode)

"""``resources/*.json``: class-name equivalence, properties, object states and placing rules."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vheval.data.graphs import read_json
from vheval.errors import DataError

__all__ = ["RESOURCE_FILES", "Resources", "load_resources"]

#: file name -> required?  (``object_script_placing.json`` and ``object_states.json`` are optional)
RESOURCE_FILES = {
    "class_name_equivalence.json": True,
    "properties_data.json": True,
    "object_states.json": False,
    "object_script_placing.json": False,
}


@dataclass(frozen=True, slots=True)
class Resources:
    """VirtualHome's object knowledge, as loaded from ``resources/``."""

    equivalence: dict[str, tuple[str, ...]]
    """Script class name -> equivalent graph class names (``"bowl" -> ("dish_bowl",)``)."""
    properties: dict[str, tuple[str, ...]]
    """Class -> properties (``GRABBABLE``, ``CAN_OPEN``, ``HAS_SWITCH``...)."""
    states: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """Class -> the states it can take (lower case, as in the file)."""
    placing: dict[str, tuple[dict[str, Any], ...]] = field(default_factory=dict)
    """Class -> where it may be placed (``{"destination", "relation", "room"}``)."""
    root: str = ""

    def equivalent_classes(self, name: str) -> tuple[str, ...]:
        """``name`` itself followed by its equivalent graph classes (no duplicates)."""
        out = [name]
        out.extend(c for c in self.equivalence.get(name, ()) if c not in out)
        return tuple(out)


def _mapping_of_lists(doc: Any, where: str) -> dict[str, tuple[Any, ...]]:
    if not isinstance(doc, dict) or not all(isinstance(v, list) for v in doc.values()):
        raise DataError("expected a JSON object mapping class names to lists", path=where)
    return {str(k): tuple(v) for k, v in doc.items()}


def load_resources(root: str | Path) -> Resources:
    """Load ``root/*.json`` (``root`` is the ``resources`` folder or a data root containing it).

    Raises:
        DataError: a required file is missing or malformed.
    """
    base = Path(root)
    if (base / "resources").is_dir():
        base = base / "resources"
    docs: dict[str, dict[str, tuple[Any, ...]]] = {}
    for name, required in RESOURCE_FILES.items():
        path = base / name
        if not path.is_file():
            if required:
                raise DataError(
                    f"missing resource file; expected {', '.join(RESOURCE_FILES)} in {base}",
                    path=path,
                    hint="run `vheval data fetch` or point --data at a root with resources/",
                )
            docs[name] = {}
            continue
        docs[name] = _mapping_of_lists(read_json(path), str(path))
    return Resources(
        equivalence={k: tuple(map(str, v)) for k, v in docs["class_name_equivalence.json"].items()},
        properties={k: tuple(map(str, v)) for k, v in docs["properties_data.json"].items()},
        states={k: tuple(map(str, v)) for k, v in docs["object_states.json"].items()},
        placing={k: tuple(v) for k, v in docs["object_script_placing.json"].items()},
        root=str(base),
    )

"""The compiled core: the interpreter's modules, compiled by mypyc at install time when a C
compiler is there, and the switch that keeps the pure-Python source authoritative.

The same ``.py`` files are the source of both cores: mypyc compiles them unchanged (their
strict type annotations are what it compiles from), so the semantics are one and the tests
check that both cores give identical results. The compiled core is used only when every one of
its modules is built from the source now on disk (``setup.py`` records each source's SHA-256 in
the generated ``vheval/_core_build.py`` when it compiles them); otherwise (``VHEVAL_PURE_PYTHON=1``,
not built, or a source edited after the build) every core module loads from its ``.py``: all
or nothing, because compiled modules call each other directly and a mix would run old code.
A stale build warns once and names the fix. This file imports only the standard library
(``setup.py`` reads :data:`CORE_MODULES` from it before anything is installed).
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import sys
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any

__all__ = ["CORE_MODULES", "GROUP", "core_status", "install"]

CORE_MODULES: tuple[str, ...] = (
    "vheval.program.parser",
    "vheval.env.actions",
    "vheval.env.batch",
    "vheval.env.context",
    "vheval.env.executor",
    "vheval.env.graph",
    "vheval.env.grounding",
    "vheval.env.manipulation",
    "vheval.env.movement",
    "vheval.env.posture",
    "vheval.env.preconditions",
    "vheval.env.refsets",
    "vheval.env.rules",
    "vheval.env.semantics",
)
"""Modules compiled together (one mypyc group): the parser and the executor's step core."""

GROUP = "vheval._core"
"""The mypyc group: its shared library is ``vheval/_core__mypyc.*.so``."""

PURE_ENV = "VHEVAL_PURE_PYTHON"
"""Set to 1: run the pure-Python core (and ``pip install`` builds none)."""

_ROOT = Path(__file__).resolve().parent.parent


def _source(mod: str) -> Path:
    return _ROOT.joinpath(*mod.split(".")).with_suffix(".py")


def _extension(mod: str) -> Path | None:
    base = _ROOT.joinpath(*mod.split("."))
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        p = base.with_name(base.name + suffix)
        if p.is_file():
            return p
    return None


def source_digest(path: Path) -> str:
    """SHA-256 of a source file (what the build records and the probe compares)."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _probe() -> tuple[str, str]:
    """(``compiled`` | ``pure`` | ``stale``, why)."""
    if os.environ.get(PURE_ENV, "") not in ("", "0"):
        return "pure", f"{PURE_ENV}={os.environ[PURE_ENV]}"
    if _extension(GROUP + "__mypyc") is None:
        return "pure", "not built (no C compiler or mypyc at install time)"
    try:
        sources: dict[str, str] = importlib.import_module("vheval._core_build").SOURCES
    except ImportError:
        return "pure", "not built (no vheval/_core_build.py)"
    for mod in CORE_MODULES:
        if _extension(mod) is None:
            return "pure", f"not built ({mod} has no compiled module)"
        src = _source(mod)
        if not src.is_file():  # an install without sources: nothing to compare or fall back to
            continue
        if sources.get(mod) != source_digest(src):
            return "stale", (f"{src.name} changed after the build; rebuild with "
                             "`pip install -e .` (or `make install`)")
    return "compiled", "mypyc"


_STATUS: tuple[str, str] | None = None


def core_status() -> dict[str, str]:
    """Which core runs: ``{"core": "compiled" | "pure", "why": ...}`` (benches record it)."""
    kind, why = _STATUS or _probe()
    return {"core": "compiled" if kind == "compiled" else "pure", "why": why}


class _PureFinder:
    """Loads every core module from its ``.py`` (ahead of the compiled ``.so`` beside it)."""

    _names = frozenset(CORE_MODULES)

    def find_spec(self, fullname: str, path: Any = None, target: ModuleType | None = None
                  ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in self._names:
            return None
        return importlib.util.spec_from_file_location(fullname, _source(fullname))


def install() -> None:
    """Decide the core once per process (``vheval/__init__`` calls it before any core import)."""
    global _STATUS
    if _STATUS is not None:
        return
    _STATUS = _probe()
    kind, why = _STATUS
    if kind == "compiled":
        return
    if kind == "stale":
        warnings.warn(f"vheval: the compiled core is stale ({why}); running the pure-Python "
                      "core meanwhile (same results, slower)", RuntimeWarning, stacklevel=3)
    sys.meta_path.insert(0, _PureFinder())

"""Repository-level pytest setup (not packaged): with the compiled core in use, its modules'
``.py`` files are not the modules that run, so doctest collection skips them (their doctests
run in a pure-Python subprocess: tests/env/test_core.py)."""

from __future__ import annotations

from vheval._core import CORE_MODULES, core_status

collect_ignore = ([m.replace(".", "/") + ".py" for m in CORE_MODULES]
                  if core_status()["core"] == "compiled" else [])

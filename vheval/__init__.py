"""vheval: evaluation and metrics for embodied household agents in VirtualHome.

Layers (imports point down only): ``program`` -> ``env`` -> ``data`` -> ``models`` ->
``metrics`` -> ``pipeline`` -> ``report``; the Typer CLI (``vheval_cli``) sits on top.
"""

from __future__ import annotations

from typing import Any

from vheval import _core

_core.install()  # before any core module is imported: compiled, or pure Python (vheval._core)

__all__ = ["__version__"]


def __getattr__(name: str) -> Any:
    """``__version__``, read from the installed metadata on first use (``importlib.metadata``
    costs more start-up than the rest of ``vheval execute``'s imports of this package)."""
    if name != "__version__":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("vheval")
    except PackageNotFoundError:  # running from a source tree without install
        value = "0.0.0+unknown"
    globals()["__version__"] = value
    return value

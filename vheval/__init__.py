"""vheval: evaluation and metrics for embodied household agents in VirtualHome.

Layers (imports point down only): ``program`` -> ``env`` -> ``data`` -> ``models`` ->
``metrics`` -> ``pipeline`` -> ``report``; the Typer CLI (``vheval_cli``) sits on top.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("vheval")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]

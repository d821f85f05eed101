"""How many CPU threads torch may use: a setting with a measured default.

Default 1 (``DEFAULT_THREADS``): on the shared 2-core machine, one intra-op thread was faster
than two for tiny-model inference under load (measurements in docs/design/models.md). Override
with :func:`set_threads` or ``$VHEVAL_THREADS``; ``0`` leaves torch's own choice.
"""

from __future__ import annotations

import os
import sys

from vheval.errors import ConfigError

__all__ = ["DEFAULT_THREADS", "apply_threads", "requested_threads", "set_threads"]

DEFAULT_THREADS = 1
_requested: int | None = None


def requested_threads() -> int:
    """The thread count in force: :func:`set_threads`, else ``$VHEVAL_THREADS``, else the default.

    Raises:
        ConfigError: ``$VHEVAL_THREADS`` is not a non-negative integer.
    """
    if _requested is not None:
        return _requested
    env = os.environ.get("VHEVAL_THREADS", "").strip()
    if not env:
        return DEFAULT_THREADS
    if not env.isdigit():
        raise ConfigError(f"VHEVAL_THREADS must be a non-negative integer, got {env!r}")
    return int(env)


def set_threads(n: int | None) -> None:
    """Choose the torch thread count (``None``: back to env/default); applied now if torch is loaded."""
    global _requested
    if n is not None and n < 0:
        raise ConfigError(f"threads must be >= 0, got {n}")
    _requested = n
    if "torch" in sys.modules:
        apply_threads()


def apply_threads() -> int:
    """Apply :func:`requested_threads` to torch (imports torch); returns torch's thread count."""
    import torch

    n = requested_threads()
    if n > 0 and torch.get_num_threads() != n:
        torch.set_num_threads(n)
    return int(torch.get_num_threads())

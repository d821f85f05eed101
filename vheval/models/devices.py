"""Which torch device and dtype the neural adapters run on (``--device``, ``--dtype``).

``auto`` is resolved once, where the run is configured, to ``cuda`` when torch sees a GPU and
``cpu`` otherwise (also when torch is not installed: then no neural adapter can run and the
baselines need no device). The resolved name is what the run's identity and manifest hold, so
a run directory never mixes CPU and GPU outputs.

Reduced precision (``bfloat16`` / ``float16``) is for GPUs only and refused on CPU: measured
here, BART-base greedy on 1 CPU thread is slower in bfloat16 than in float32 (see
docs/design/models.md, "Inference"), and half precision changes the outputs, so it is never a
silent default. torch is imported inside the functions.
"""

from __future__ import annotations

import importlib
from typing import Any

from vheval.errors import ConfigError

__all__ = ["DEVICES", "DTYPES", "check_dtype", "cuda_available", "resolve_device", "torch_dtype"]

#: what ``--device`` accepts
DEVICES: tuple[str, ...] = ("auto", "cpu", "cuda")
#: what ``--dtype`` accepts (float32 first: the default)
DTYPES: tuple[str, ...] = ("float32", "bfloat16", "float16")


def cuda_available() -> bool:
    """Whether torch is installed and sees a CUDA device (tests monkeypatch this)."""
    try:
        torch: Any = importlib.import_module("torch")
    except ImportError:
        return False
    return bool(torch.cuda.is_available())


def resolve_device(device: str) -> str:
    """``auto`` -> ``cuda`` when available, else ``cpu``; ``cpu`` / ``cuda`` as given.

    Raises:
        ConfigError: an unknown name, or ``cuda`` asked for where none is available.
    """
    if device not in DEVICES:
        raise ConfigError(f"device must be one of {', '.join(DEVICES)}, got {device!r}")
    if device == "auto":
        return "cuda" if cuda_available() else "cpu"
    if device == "cuda" and not cuda_available():
        raise ConfigError("--device cuda but torch sees no CUDA device",
                          hint="use --device auto (cuda when present, else cpu) or --device cpu")
    return device


def check_dtype(dtype: str, device: str) -> None:
    """Refuse an unknown dtype, or reduced precision on CPU (slower there, and it changes
    outputs: ask for it on a GPU only).

    Raises:
        ConfigError: the reason and the fix.
    """
    if dtype not in DTYPES:
        raise ConfigError(f"dtype must be one of {', '.join(DTYPES)}, got {dtype!r}")
    if dtype != "float32" and device == "cpu":
        raise ConfigError(
            f"--dtype {dtype} is for GPUs: on CPU it is slower than float32 (measured) and "
            "changes the outputs",
            hint="use --dtype float32 on CPU, or --device cuda / auto on a machine with a GPU")


def torch_dtype(dtype: str) -> Any:
    """The ``torch.dtype`` of a :data:`DTYPES` name."""
    if dtype not in DTYPES:
        raise ConfigError(f"dtype must be one of {', '.join(DTYPES)}, got {dtype!r}")
    torch: Any = importlib.import_module("torch")
    return getattr(torch, dtype)

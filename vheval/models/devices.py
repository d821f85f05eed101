"""Which torch device and dtype the neural adapters run on (``--device``, ``--dtype``).

``auto`` is resolved once, where the run is configured, to ``cuda`` when torch sees a GPU and
``cpu`` otherwise (also when torch is not installed: then no neural adapter can run and the
baselines need no device). The resolved name is what the run's identity and manifest hold, so
a run directory never mixes CPU and GPU outputs.

Reduced precision changes the outputs, so it is never a default; asked for, it is recorded
(identity, manifest, cache key). On CPU, ``bfloat16`` is allowed (measured here, BART-base
greedy on one thread of this AMX/AVX512-BF16 Xeon: about half the CPU time of float32; on a
CPU without bf16 units it is emulated and slower) and ``float16`` is refused (see
:data:`CPU_REFUSED` and docs/design/models.md, "Threads and precision"). torch is imported
inside the functions.
"""

from __future__ import annotations

import importlib
from typing import Any

from vheval.errors import ConfigError

__all__ = ["CPU_REFUSED", "DEVICES", "DTYPES", "check_dtype", "cuda_available", "resolve_device", "torch_dtype"]

#: what ``--device`` accepts
DEVICES: tuple[str, ...] = ("auto", "cpu", "cuda")
#: what ``--dtype`` accepts (float32 first: the default)
DTYPES: tuple[str, ...] = ("float32", "bfloat16", "float16")
#: dtypes refused on CPU, with the reason (measured: scripts/measure_cpu_settings.py)
CPU_REFUSED: dict[str, str] = {
    "float16": "float16 matrix products on CPU are not faster than float32 here and change "
               "the outputs",
}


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
    """Refuse an unknown dtype, or one of :data:`CPU_REFUSED` on CPU.

    Raises:
        ConfigError: the reason and the fix.
    """
    if dtype not in DTYPES:
        raise ConfigError(f"dtype must be one of {', '.join(DTYPES)}, got {dtype!r}")
    if device == "cpu" and dtype in CPU_REFUSED:
        raise ConfigError(
            f"--dtype {dtype} is for GPUs: {CPU_REFUSED[dtype]} (measured)",
            hint="use --dtype float32 (or bfloat16) on CPU, or --device cuda / auto on a "
            "machine with a GPU")


def torch_dtype(dtype: str) -> Any:
    """The ``torch.dtype`` of a :data:`DTYPES` name."""
    if dtype not in DTYPES:
        raise ConfigError(f"dtype must be one of {', '.join(DTYPES)}, got {dtype!r}")
    torch: Any = importlib.import_module("torch")
    return getattr(torch, dtype)

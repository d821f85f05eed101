"""Shared plumbing of the Hugging Face adapters: offline loading, decoding, seeded sampling.

Imported only by ``hf_sum`` / ``hf_apm`` / ``tiny``, which are themselves loaded lazily; torch
and transformers are imported inside the functions.
"""

from __future__ import annotations

import dataclasses
import hashlib
import pickle
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from vheval.errors import AdapterError

from .checkpoint import Checkpoint
from .threads import apply_threads
from .types import Decoding

__all__ = ["backend", "cast_model", "check_device", "checkpoint_decoding", "file_generation",
           "generate", "generation_kwargs", "load_pretrained", "placement", "processor_settings",
           "quiet", "refused_pickle"]


def backend(name: str) -> Any:
    """Import ``torch`` / ``transformers``, or say how to install them (an ``AdapterError``,
    raised while the run is still being configured)."""
    import importlib

    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise AdapterError(
            f"{name} is not installed; the neural SUM/APM adapters (and the bundled default "
            "checkpoints) need it",
            hint="pip install 'vheval[models]' (pins torch==2.13.0, the CPU build), or run "
            "the baselines: --sum oracle --apm retrieval",
        ) from exc


def quiet() -> None:
    """Silence transformers' progress bars and info logs (they would break rich output)."""
    import importlib

    logging: Any = importlib.import_module("transformers.utils.logging")
    logging.set_verbosity_error()
    logging.disable_progress_bar()


def check_device(device: str) -> None:
    """Raise AdapterError for a device torch cannot use (before loading any weights)."""
    torch = backend("torch")

    if device == "cpu":
        return
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise AdapterError(f"device {device!r} requested but CUDA is not available",
                               hint="use --device cpu")
        return
    if device == "mps" and torch.backends.mps.is_available():
        return
    raise AdapterError(f"unsupported device {device!r}", hint="use --device cpu or --device cuda")


def load_pretrained(
    cls_name: str, ckpt: Checkpoint, *, device: str, trust_remote_code: bool, **kwargs: Any
) -> Any:
    """``transformers.<cls_name>.from_pretrained`` offline, safetensors unless allowed, eval mode."""
    transformers = backend("transformers")

    check_device(device)
    apply_threads()
    quiet()
    cls = getattr(transformers, cls_name)
    try:
        model = cls.from_pretrained(
            str(ckpt.path), local_files_only=True, use_safetensors=ckpt.safetensors,
            trust_remote_code=False, weights_only=True, **kwargs,  # shipped code never runs
        )
    except pickle.UnpicklingError as exc:
        raise refused_pickle(ckpt, exc) from None
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise AdapterError(
            f"cannot load {ckpt.source!r} as {cls_name}: {exc}",
            hint="check that the folder was written by save_pretrained for this architecture",
        ) from exc
    except Exception as exc:
        if is_safetensors_error(exc):
            raise bad_weights(sorted(Path(ckpt.path).glob("*.safetensors")) or [ckpt.path],
                              exc) from None
        raise
    return model.to(device).eval()


def is_safetensors_error(exc: BaseException) -> bool:
    """An error of the safetensors reader (an empty, truncated or foreign weights file)."""
    return type(exc).__module__.startswith("safetensors") or type(exc).__name__ in (
        "SafetensorError", "HeaderTooLarge")


def bad_weights(files: Sequence[str | Path], exc: BaseException) -> AdapterError:
    """The input error for weights the safetensors reader refused, naming the file(s)."""
    return AdapterError(
        f"{', '.join(str(f) for f in files)}: not a valid safetensors file ({exc})",
        hint="the weights are empty, truncated or not safetensors (a pickle renamed?): copy the "
             "checkpoint again, or rewrite it with save_pretrained(..., safe_serialization=True)")


def cast_model(model: Any, dtype: str) -> str:
    """Cast ``model``'s floating-point weights to ``dtype`` in place; returns ``dtype``."""
    from .devices import torch_dtype

    model.to(dtype=torch_dtype(dtype))
    return dtype


def placement(device: str, dtype: str) -> dict[str, str]:
    """``describe()`` entries for where a model runs: absent for the CPU / float32 default (so
    the cache keys of CPU runs stay what they were), else ``device`` and / or ``dtype``, so
    GPU or half-precision outputs never share cache entries with CPU float32 ones."""
    out: dict[str, str] = {}
    if device != "cpu":
        out["device"] = device
    if dtype != "float32":
        out["dtype"] = dtype
    return out


def refused_pickle(ckpt: Checkpoint, exc: BaseException) -> AdapterError:
    """The error for pickle weights that hold more than tensors: ``torch.load`` with
    ``weights_only=True`` refused them, so none of their code ran."""
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return AdapterError(
        f"refused to load {ckpt.source!r}: its pickle weights hold objects other than tensors "
        f"(torch.load(weights_only=True): {first[:200]}); none of them was run",
        hint="vheval never unpickles arbitrary objects, even with --allow-pickle: convert the "
        "checkpoint to safetensors where you trust it (save_pretrained(..., "
        "safe_serialization=True))",
    )


def load_tokenizer(ckpt: Checkpoint, *, trust_remote_code: bool) -> Any:
    """The checkpoint's tokenizer (AutoTokenizer, offline)."""
    from transformers import AutoTokenizer

    try:
        return AutoTokenizer.from_pretrained(
            str(ckpt.path), local_files_only=True, trust_remote_code=False  # (README, Models)
        )
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise AdapterError(f"checkpoint {ckpt.source!r} has no usable tokenizer: {exc}") from exc


def generation_kwargs(decoding: Decoding) -> dict[str, Any]:
    """``generate()`` keyword arguments for ``decoding`` (sampling is pure: top_k=0, top_p=1)."""
    common: dict[str, Any] = {"max_new_tokens": decoding.max_new_tokens}
    if decoding.strategy == "greedy":
        return {**common, "do_sample": False, "num_beams": 1}
    if decoding.strategy == "beam":
        return {**common, "do_sample": False, "num_beams": decoding.num_beams,
                "early_stopping": True}
    return {**common, "do_sample": True, "num_beams": 1, "temperature": decoding.temperature,
            "top_k": 0, "top_p": 1.0}


def item_seed(seed: int, key: bytes) -> int:
    """A per-input seed, so a sampled output does not depend on batch composition."""
    return int.from_bytes(hashlib.sha256(str(seed).encode() + b"\0" + key).digest()[:4], "big")


def generate(
    run: Callable[[slice, dict[str, Any]], Any],
    n: int,
    decoding: Decoding,
    keys: Sequence[bytes],
) -> list[Any]:
    """Call ``run(batch_slice, kwargs)`` once for the batch, or once per item when sampling.

    ``run`` returns a tensor of token ids (rows = items); sampling seeds torch per item from
    ``(decoding.seed, keys[i])``.

    Raises:
        AdapterError: ``generate`` itself failed (shape, dtype or missing-input errors).
    """
    import torch

    kwargs = generation_kwargs(decoding)
    try:
        with torch.inference_mode():
            if decoding.strategy != "sample":
                return list(run(slice(0, n), kwargs))
            rows = []
            for i in range(n):
                torch.manual_seed(item_seed(int(decoding.seed or 0), keys[i]))
                rows.extend(list(run(slice(i, i + 1), kwargs)))
            return rows
    except (RuntimeError, ValueError, TypeError, IndexError) as exc:
        raise AdapterError(f"generation failed ({decoding.strategy}): {exc}",
                           hint="the checkpoint may need inputs this adapter does not give it "
                           "(a text prompt, another processor)") from exc


#: generation settings a checkpoint's files may set that change what ``generate`` produces
#: (beyond the strategy vheval passes); recorded in ``describe()`` when not the library default
_FILE_GENERATION = ("num_beams", "do_sample", "no_repeat_ngram_size", "forced_bos_token_id",
                    "forced_eos_token_id", "length_penalty", "early_stopping",
                    "repetition_penalty", "min_length", "min_new_tokens",
                    "encoder_no_repeat_ngram_size", "bad_words_ids", "top_k", "top_p",
                    "temperature", "diversity_penalty", "num_beam_groups")


def file_generation(model: Any) -> dict[str, Any]:
    """The generation settings of ``model``'s files (``generation_config.json`` or, for older
    repos, ``config.json``) that differ from the library defaults: ``generate`` applies them
    unless vheval overrides them (it passes only the strategy, beams and max_new_tokens)."""
    transformers = backend("transformers")
    default = transformers.GenerationConfig()
    gen = getattr(model, "generation_config", None)
    out: dict[str, Any] = {}
    for key in _FILE_GENERATION:
        value = getattr(gen, key, None)
        if value is not None and value != getattr(default, key, None):
            out[key] = value
    return out


def checkpoint_decoding(model: Any, fallback: Decoding) -> Decoding:
    """The decoding a checkpoint's files ask for when the user gave none: beam search with
    the file's ``num_beams`` (BART's 4), else ``fallback`` (greedy). Sampling defaults in a
    file are not followed: vheval samples only when asked, with a seed."""
    beams = int(file_generation(model).get("num_beams", 1) or 1)
    if beams > 1:
        return Decoding("beam", beams, fallback.max_new_tokens)
    return fallback


def processor_settings(processor: Any) -> dict[str, Any]:
    """What an image processor does to an image (for ``describe()``): class, resize target,
    crop, rescale and normalisation constants, as loaded from ``preprocessor_config.json``."""
    out: dict[str, Any] = {"type": type(processor).__name__}
    for key in ("size", "crop_size", "do_resize", "do_center_crop", "do_rescale",
                "rescale_factor", "do_normalize", "image_mean", "image_std", "resample",
                "do_convert_rgb"):
        value = getattr(processor, key, None)
        if value is None:
            continue
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            value = {k: v for k, v in dataclasses.asdict(value).items() if v is not None}
        elif hasattr(value, "items"):
            value = {k: v for k, v in dict(value).items() if v is not None}
        elif isinstance(value, tuple):
            value = list(value)
        elif not isinstance(value, (bool, int, float, str, list)):
            value = int(value) if hasattr(value, "__int__") else str(value)
        out[key] = value
    return out

"""Finding checkpoint folders offline, refusing unsafe weights, and digesting them.

A checkpoint is either a local folder (``--apm bart=PATH``) or a Hugging Face model id resolved
from the local cache only (``local_files_only``): nothing is downloaded while evaluating. Every
failure happens here, before any model is built, as an :class:`AdapterError` that names the
checkpoint and the two ways to provide it.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from vheval.digest import file_sha256
from vheval.errors import AdapterError

__all__ = ["BUNDLED_PREFIX", "DEFAULT_CHECKPOINTS", "Checkpoint", "assets_digest",
           "checkpoint_digest", "resolve_checkpoint"]

#: public default checkpoints (``--sum blip`` / ``--apm bart`` without ``=PATH``)
DEFAULT_CHECKPOINTS: dict[str, str] = {
    "blip": "Salesforce/blip-image-captioning-base",
    "git": "microsoft/git-base-coco",
    "vision-encoder-decoder": "nlpconnect/vit-gpt2-image-captioning",
    "bart": "facebook/bart-base",
    "t5": "google-t5/t5-small",
    "bert": "google-bert/bert-base-uncased",
    "roberta": "FacebookAI/roberta-base",
}

#: ``--apm bart=bundled:apm-bart-il`` names a checkpoint shipped in ``checkpoints/``
BUNDLED_PREFIX = "bundled:"

_SAFE = ("model.safetensors", "model.safetensors.index.json")
_PICKLE = ("pytorch_model.bin", "pytorch_model.bin.index.json")


@dataclass(frozen=True, slots=True)
class Checkpoint:
    """A checkpoint folder that exists locally and holds acceptable weights."""

    source: str
    """What the user asked for: a model id or the folder as given."""
    path: Path
    """The local folder (a Hugging Face cache snapshot or the user's folder)."""
    safetensors: bool
    """True when the weights are safetensors (False only with ``allow_pickle``)."""
    digest: str
    """``sha256:<hex>`` over config and weight files (see :func:`checkpoint_digest`)."""


def _check_local_folder(adapter: str, source: str, role: str) -> str:
    """The fix for a local checkpoint folder that does not exist (no download can help)."""
    return (
        f"check the path (relative to {Path.cwd()}); a checkpoint folder holds config.json and "
        f"model.safetensors, e.g. one written by `vheval train {role} --out DIR`; the bundled "
        f"ones are `--{role} {adapter}=bundled:NAME`"
    )


def _how_to_provide(adapter: str, source: str, role: str) -> str:
    return (
        f"either put {source!r} into the local Hugging Face cache on a machine with network "
        f"(`hf download {source}`, then copy ~/.cache/huggingface or set HF_HOME), or pass a "
        f"local checkpoint folder: `--{role} {adapter}=PATH` (e.g. one written by `vheval train`)"
    )


def _weight_files(folder: Path) -> tuple[list[Path], bool]:
    safe = sorted(folder.glob("*.safetensors"))
    if safe:
        return safe, True
    # pickle weights are returned either way (unsafe flag False); the caller decides
    return sorted(folder.glob("pytorch_model*.bin")), False


def resolve_checkpoint(
    adapter: str,
    source: str | None,
    *,
    role: str,
    allow_pickle: bool = False,
    cache_dir: str | Path | None = None,
    trust_remote_code: bool = False,
) -> Checkpoint:
    """Locate ``source`` (folder or cached model id; ``None`` = the adapter's default) offline.

    Args:
        adapter: registry name (``blip``, ``bart``...), used for the default and in messages.
        source: a local folder, a Hugging Face id, or ``None``.
        role: ``sum`` or ``apm`` (the CLI flag named in messages).
        allow_pickle: accept ``pytorch_model.bin`` weights (still loaded with
            ``torch.load(weights_only=True)``: tensors only, never arbitrary objects).
        cache_dir: Hugging Face hub cache to look in (default: ``HF_HUB_CACHE`` / ``HF_HOME``).
        trust_remote_code: accept a checkpoint that declares its own code (``auto_map``).

    Raises:
        AdapterError: no default, folder or cache entry missing, no weights, pickle-only
            weights without ``allow_pickle``, or ``auto_map`` without ``trust_remote_code``.
    """
    if source is None:
        if adapter not in DEFAULT_CHECKPOINTS:
            raise AdapterError(
                f"{role.upper()} adapter {adapter!r} has no default checkpoint",
                hint=f"pass one: `--{role} {adapter}=PATH` (a folder) or `--{role} {adapter}=org/name`",
            )
        source = DEFAULT_CHECKPOINTS[adapter]
    bundled = source.startswith(BUNDLED_PREFIX)
    folder = _bundled(source, role) if bundled else Path(source).expanduser()
    if folder.is_dir():
        local = folder.resolve()
    elif folder.exists():
        raise AdapterError(f"checkpoint {source!r} is a file; expected a checkpoint folder")
    elif source.startswith((".", "/", "~")) or source.count("/") > 1:
        raise AdapterError(
            f"checkpoint folder {source!r} does not exist",
            hint=_check_local_folder(adapter, source, role),
        )
    else:
        local = _from_hf_cache(adapter, source, role, cache_dir)
    if not (local / "config.json").is_file():
        raise AdapterError(
            f"checkpoint {source!r} ({local}) has no config.json",
            hint=_how_to_provide(adapter, source, role),
        )
    weights, safe = _weight_files(local)
    if not weights:
        raise AdapterError(
            f"checkpoint {source!r} ({local}) holds no weights (expected {_SAFE[0]})",
            hint=_how_to_provide(adapter, source, role),
        )
    if not safe and not allow_pickle:
        raise AdapterError(
            f"checkpoint {source!r} has only pickle weights ({weights[0].name}), which can run "
            "arbitrary code when loaded",
            hint="convert it to safetensors, or pass --allow-pickle if you trust its origin",
        )
    if not trust_remote_code:
        _refuse_remote_code(local, source)
    return Checkpoint(source, local, safe, checkpoint_digest(local, weights))


#: the files in which a checkpoint can name its own classes (``auto_map``)
_CODE_DECLARING = ("config.json", "tokenizer_config.json", "preprocessor_config.json",
                   "processor_config.json", "image_processor_config.json")


def _refuse_remote_code(folder: Path, source: str) -> None:
    """Raise when a checkpoint declares code of its own (``auto_map``): transformers would fall
    back to a built-in class without a word, or run that code with ``trust_remote_code``."""
    import json

    from vheval.jsonstrict import check_unique_keys

    for name in _CODE_DECLARING:
        path = folder / name
        if not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
            doc = json.loads(text)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise AdapterError(f"checkpoint {source!r}: {name} is not valid JSON: {exc}") from None
        check_unique_keys(text, doc, path=path, what="checkpoint config")
        if isinstance(doc, dict) and doc.get("auto_map"):
            classes = doc["auto_map"]
            shown = ", ".join(sorted(map(str, classes))) if isinstance(classes, dict) \
                else str(classes)
            raise AdapterError(
                f"checkpoint {source!r} declares its own code (auto_map in {name}: {shown}); "
                "vheval runs no code shipped in checkpoints unless told to",
                hint="pass --trust-remote-code to load it anyway: vheval then loads the weights "
                "into its own built-in class for the architecture and still never imports or "
                "runs the shipped code (a model that needs that code fails to load); or use a "
                "checkpoint without auto_map",
            )


def _bundled(source: str, role: str) -> Path:
    """``bundled:NAME`` -> the checkpoint folder shipped in the repository's ``checkpoints/``."""
    from vheval.paths import BUNDLED_CHECKPOINTS

    name = source[len(BUNDLED_PREFIX):]
    folder = BUNDLED_CHECKPOINTS / name
    if not name or "/" in name or not folder.is_dir():
        known = sorted(p.name for p in BUNDLED_CHECKPOINTS.glob("*") if p.is_dir())
        raise AdapterError(
            f"no bundled checkpoint {name!r} in {BUNDLED_CHECKPOINTS}",
            hint=f"use one of: {', '.join(f'bundled:{k}' for k in known) or '(none)'}; "
            f"or rebuild them with scripts/build_checkpoints.sh, or pass --{role} NAME=PATH",
        )
    return folder


def _from_hf_cache(adapter: str, repo_id: str, role: str, cache_dir: str | Path | None) -> Path:
    try:
        from huggingface_hub import snapshot_download
        from huggingface_hub.errors import HFValidationError, LocalEntryNotFoundError
    except ImportError as exc:
        raise AdapterError(
            f"cannot look up {repo_id!r}: huggingface_hub is not installed",
            hint="pip install 'vheval[models]'",
        ) from exc
    try:
        return Path(snapshot_download(repo_id, local_files_only=True, cache_dir=cache_dir))
    except (LocalEntryNotFoundError, HFValidationError, OSError) as exc:
        raise AdapterError(
            f"checkpoint {repo_id!r} for {role.upper()} {adapter!r} is neither a local folder "
            f"({Path(repo_id).resolve()} does not exist) nor in the local Hugging Face cache, "
            "and vheval never downloads while evaluating",
            hint=_how_to_provide(adapter, repo_id, role),
        ) from exc


def _file_sha(path: Path) -> str:
    return file_sha256(path)


def checkpoint_digest(folder: Path, weights: list[Path] | None = None) -> str:
    """``sha256:<hex>`` over config.json, generation_config.json and the weight files.

    Two folders with the same config and weights digest equal whatever their paths; a file's
    hash is memoised per stat identity, ctime included (``vheval.digest``), so repeated builds
    do not rehash gigabytes and a rewritten file is never taken for the old one.
    """
    if weights is None:
        weights, _ = _weight_files(folder)
    sha = hashlib.sha256()
    for name in ("config.json", "generation_config.json"):
        if (folder / name).is_file():
            sha.update(name.encode() + b"\0" + _file_sha(folder / name).encode())
    for path in sorted(weights):
        sha.update(path.name.encode() + b"\0" + _file_sha(path).encode())
    return "sha256:" + sha.hexdigest()


#: files besides config and weights that change a model's output: tokenizer and processor
_ASSETS = ("tokenizer*", "*vocab*", "merges.txt", "special_tokens_map.json", "added_tokens.json",
           "preprocessor_config.json", "processor_config.json", "image_processor*.json", "*.model")


def assets_digest(folder: Path) -> str:
    """``sha256:<hex>`` over the tokenizer and image-processor files of a checkpoint folder.

    Not part of :func:`checkpoint_digest` (which names the checkpoint in manifests): the
    pipeline adds it to cache keys, so an edited tokenizer next to unchanged weights is never
    served the old outputs.
    """
    sha = hashlib.sha256()
    names = sorted({p.name for pattern in _ASSETS for p in folder.glob(pattern) if p.is_file()})
    for name in names:
        sha.update(name.encode() + b"\0" + _file_sha(folder / name).encode())
    return "sha256:" + sha.hexdigest()

"""Hugging Face image captioners as SUMs: ``blip``, ``git``, ``vision-encoder-decoder``, ``hf``.

Each factory resolves the checkpoint offline first (``AdapterError`` before any work), then
loads model, tokenizer and the PIL image processor (``backend="pil"``: no torchvision, the same
pixels everywhere). ``summarize`` batches the observations' images through ``generate``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from vheval.errors import AdapterError

from . import _hf
from .checkpoint import Checkpoint, resolve_checkpoint
from .types import Decoding, Observation

__all__ = [
    "SUM_DECODING",
    "HFCaptioner",
    "build_blip",
    "build_git",
    "build_hf",
    "build_vision_encoder_decoder",
]

#: default decoding for captioners: greedy, captions are short
SUM_DECODING = Decoding(max_new_tokens=40)

_CLASSES = {
    "blip": "BlipForConditionalGeneration",
    "git": "GitForCausalLM",
    "vision-encoder-decoder": "VisionEncoderDecoderModel",
    "hf": "AutoModelForImageTextToText",
}


@dataclass(slots=True)
class HFCaptioner:
    """SceneSummarizer over a Hugging Face image-to-text model."""

    name: str
    checkpoint: Checkpoint
    model: Any
    processor: Any
    tokenizer: Any
    device: str = "cpu"
    decoding: Decoding = field(default_factory=lambda: SUM_DECODING)
    output_depends_on: ClassVar[frozenset[str]] = frozenset({"image"})
    """A captioner sees the image and nothing else (no prompt text)."""
    last_distinct: int = 0
    """Distinct images in the last :meth:`summarize` call (reported by the benchmark)."""
    dtype: str = "float32"
    """The weights' precision (:meth:`set_dtype`; ``--dtype``)."""

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "args": {"checkpoint": self.checkpoint.source},
                               "checkpoint_digest": self.checkpoint.digest,
                               "decoding": self.decoding.to_dict(),
                               "processor": _hf.processor_settings(self.processor)}
        out.update(_hf.placement(self.device, self.dtype))
        generation = _hf.file_generation(self.model)
        if generation:
            out["decoding"]["from_checkpoint"] = generation
        return out

    def summarize(self, observations: Sequence[Observation]) -> list[str]:
        """Captions for ``observations``; the image processor and ``generate`` run once per
        distinct image (repeated observations, e.g. closed-loop steps that change nothing, or
        precomputed image files reused across episodes)."""
        if not observations:
            return []
        out, _pixels = self.generate_ids(observations)
        return [t.strip() for t in self.tokenizer.batch_decode(out, skip_special_tokens=True)]

    def generate_ids(self, observations: Sequence[Observation]) -> tuple[list[Any], Any]:
        """``(token-id rows, pixel_values)``: the generated captions before decoding, and the
        images as the model saw them (the latent coupling, ``vheval.models.latent``, reads both)."""
        images = [_image_of(obs, self.name) for obs in observations]
        keys = [hashlib.sha256(f"{im.size}{im.mode}".encode() + im.tobytes()).digest()
                for im in images]
        first: dict[bytes, int] = {}
        for i, key in enumerate(keys):
            first.setdefault(key, i)
        rows = list(first.values())
        self.last_distinct = len(rows)
        distinct = [images[i] for i in rows]
        pixels = self.processor(images=distinct, return_tensors="pt")["pixel_values"].to(
            self.device, dtype=self._dtype())
        seeds = [hashlib.sha256(im.tobytes()).digest() for im in distinct]

        def run(batch: slice, kwargs: dict[str, Any]) -> Any:
            return self.model.generate(pixel_values=pixels[batch], **kwargs)

        out = _hf.generate(run, len(distinct), self.decoding, seeds)
        slot = {keys[i]: j for j, i in enumerate(rows)}
        index = [slot[k] for k in keys]
        return [out[j] for j in index], pixels[index]

    def set_dtype(self, dtype: str) -> None:
        """Cast the weights to ``dtype`` (a :data:`vheval.models.devices.DTYPES` name)."""
        self.dtype = _hf.cast_model(self.model, dtype)

    def _dtype(self) -> Any:
        return next(self.model.parameters()).dtype


def _image_of(obs: Observation, name: str) -> Any:
    """The observation's image as RGB: ``image``, else the file at ``image_path``."""
    if obs.image is not None:
        return obs.image.convert("RGB")
    if obs.image_path:
        from PIL import Image, UnidentifiedImageError

        try:
            with Image.open(obs.image_path) as im:
                return im.convert("RGB")
        except (OSError, UnidentifiedImageError) as exc:
            raise AdapterError(f"cannot read image {obs.image_path!r} (episode "
                               f"{obs.episode_id!r}, step {obs.step}): {exc}") from exc
    raise AdapterError(
        f"SUM {name!r} needs an image (episode {obs.episode_id!r}, step {obs.step}) and got none"
    )


def _build(
    name: str, arg: str | None, *, device: str, allow_pickle: bool, trust_remote_code: bool,
    decoding: Decoding | None,
) -> HFCaptioner:
    ckpt = resolve_checkpoint(name, arg, role="sum", allow_pickle=allow_pickle,
                              trust_remote_code=trust_remote_code)
    model = _hf.load_pretrained(_CLASSES[name], ckpt, device=device,
                                trust_remote_code=trust_remote_code)
    from transformers import AutoImageProcessor

    try:
        processor = AutoImageProcessor.from_pretrained(
            str(ckpt.path), local_files_only=True, backend="pil",
            trust_remote_code=False,  # shipped code never runs (README, Models)
        )
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise AdapterError(f"checkpoint {ckpt.source!r} has no usable image processor: {exc}",
                           hint="it needs a preprocessor_config.json") from exc
    tokenizer = _hf.load_tokenizer(ckpt, trust_remote_code=trust_remote_code)
    chosen = decoding or _hf.checkpoint_decoding(model, SUM_DECODING)
    return HFCaptioner(name, ckpt, model, processor, tokenizer, device, chosen)


def build_blip(arg: str | None, **kw: Any) -> HFCaptioner:
    """``--sum blip[=PATH]`` (default Salesforce/blip-image-captioning-base)."""
    return _build("blip", arg, **kw)


def build_git(arg: str | None, **kw: Any) -> HFCaptioner:
    """``--sum git[=PATH]`` (default microsoft/git-base-coco)."""
    return _build("git", arg, **kw)


def build_vision_encoder_decoder(arg: str | None, **kw: Any) -> HFCaptioner:
    """``--sum vision-encoder-decoder[=PATH]`` (default nlpconnect/vit-gpt2-image-captioning)."""
    return _build("vision-encoder-decoder", arg, **kw)


def build_hf(arg: str | None, **kw: Any) -> HFCaptioner:
    """``--sum hf=PATH|org/name``: any AutoModelForImageTextToText checkpoint."""
    return _build("hf", arg, **kw)

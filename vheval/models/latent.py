"""Latent coupling: SUM's decoder hidden states, projected, as the APM encoder's input embeddings.

``--coupling text`` (the default) connects SUM and APM by the caption text. ``--coupling latent``
connects them as the seed method does: the SUM decodes its caption as usual (it is still
recorded and scored), then its **last decoder hidden states over the generated caption tokens**
(one vector per generated token, taken at the position of that token, teacher-forced over the
SUM's own output) go through a projection into the APM's embedding space and take the place of
the summary in the APM input::

    embed("task: ... | scene:") ++ P(h_1 .. h_n) ++ embed("| done: ... | next: program")

The text around the summary is :func:`vheval.models.prompt.apm_input`'s template, split at the
summary, so the APM still reads the task and history. ``P`` is a learned ``Linear(d_sum, d_apm)``
or the identity (allowed only when the widths match), saved as ``latent_projection.json`` (+
``latent_projection/projection.safetensors`` for a linear map) in a checkpoint folder. Nothing here knows
about words: captions are token-id sequences from the SUM's own tokenizer, the template is
tokenized by the APM's tokenizer, whatever its kind. See docs/design/training.md ("Latent
coupling").

torch is imported inside functions: importing this module is cheap.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from vheval.errors import AdapterError, ConfigError

from .prompt import apm_input
from .types import ActionRequest, Observation

if TYPE_CHECKING:
    import torch

__all__ = [
    "COUPLINGS",
    "PROJECTION_CARD",
    "PROJECTION_WEIGHTS",
    "Coupling",
    "LatentCoupling",
    "ProjectionKind",
    "apm_embeds",
    "build_coupling",
    "caption_hidden",
    "caption_token_ids",
    "check_coupling",
    "find_projection",
    "load_projection",
    "make_projection",
    "projection_digest",
    "save_projection",
]

Coupling = Literal["text", "latent"]
COUPLINGS: tuple[str, ...] = ("text", "latent")
ProjectionKind = Literal["auto", "linear", "identity"]
PROJECTION_CARD = "latent_projection.json"
#: in a subfolder, so the SUM/APM ``checkpoint_digest`` (top-level ``*.safetensors``) covers the
#: model alone and the projection has its own digest in the latent cache key
PROJECTION_WEIGHTS = "latent_projection/projection.safetensors"
_MARK = "\x00SUMMARY\x00"


def check_coupling(value: str) -> Coupling:
    """``value`` if it is a coupling name, else ConfigError."""
    if value not in COUPLINGS:
        raise ConfigError(f"coupling must be text or latent, got {value!r}")
    return value  # type: ignore[return-value]


# -- projection --------------------------------------------------------------------------------


def make_projection(d_sum: int, d_apm: int, kind: ProjectionKind = "auto", *,
                    seed: int = 0) -> Any:
    """A ``torch.nn.Linear(d_sum, d_apm)`` (seeded) or ``torch.nn.Identity``.

    ``auto``: identity when the widths match, else linear.

    Raises:
        ConfigError: identity asked for different widths, or an unknown kind.
    """
    import torch

    if kind not in ("auto", "linear", "identity"):
        raise ConfigError(f"projection must be auto, linear or identity, got {kind!r}")
    if kind == "identity" or (kind == "auto" and d_sum == d_apm):
        if d_sum != d_apm:
            raise ConfigError(f"an identity projection needs equal widths; SUM hidden size is "
                              f"{d_sum}, APM embedding size {d_apm}",
                              hint="use --projection linear (or auto)")
        proj: Any = torch.nn.Identity()
    else:
        gen = torch.Generator().manual_seed(seed)
        proj = torch.nn.Linear(d_sum, d_apm)
        with torch.no_grad():
            bound = 1.0 / d_sum ** 0.5
            proj.weight.uniform_(-bound, bound, generator=gen)
            proj.bias.zero_()
    proj.d_sum, proj.d_apm = d_sum, d_apm
    return proj


def projection_digest(proj: Any) -> str:
    """sha256 over the projection's kind, widths and weights (part of latent cache keys)."""
    h = hashlib.sha256(f"{_kind(proj)}:{proj.d_sum}->{proj.d_apm}".encode())
    for name, tensor in sorted(proj.state_dict().items()):
        h.update(name.encode() + b"\0")
        h.update(tensor.detach().cpu().contiguous().float().numpy().tobytes())
    return h.hexdigest()


def _kind(proj: Any) -> str:
    import torch

    return "identity" if isinstance(proj, torch.nn.Identity) else "linear"


def save_projection(proj: Any, folder: Path, *, extra: dict[str, Any] | None = None) -> Path:
    """Write ``latent_projection.json`` (+ :data:`PROJECTION_WEIGHTS` for a linear map) into
    ``folder``."""
    from safetensors.torch import save_file

    folder.mkdir(parents=True, exist_ok=True)
    kind = _kind(proj)
    if kind == "linear":
        state = {k: v.detach().cpu().contiguous() for k, v in proj.state_dict().items()}
        (folder / PROJECTION_WEIGHTS).parent.mkdir(parents=True, exist_ok=True)
        save_file(state, str(folder / PROJECTION_WEIGHTS))
    else:
        (folder / PROJECTION_WEIGHTS).unlink(missing_ok=True)
    card = {"schema_version": 1, "kind": kind, "d_sum": int(proj.d_sum), "d_apm": int(proj.d_apm),
            "digest": projection_digest(proj), **(extra or {})}
    path = folder / PROJECTION_CARD
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(card, indent=2) + "\n")
    tmp.replace(path)
    return path


def load_projection(folder: Path) -> Any:
    """The projection saved in ``folder``.

    Raises:
        AdapterError: unreadable card, missing or mismatched weights.
    """
    from safetensors.torch import load_file

    path = folder / PROJECTION_CARD
    try:
        card = json.loads(path.read_text())
        kind, d_sum, d_apm = str(card["kind"]), int(card["d_sum"]), int(card["d_apm"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise AdapterError(f"{path} is not a readable latent projection card: {exc}") from exc
    if kind not in ("linear", "identity"):
        raise AdapterError(f"{path}: unknown projection kind {kind!r}")
    proj = make_projection(d_sum, d_apm, kind)  # type: ignore[arg-type]
    if kind == "linear":
        weights = folder / PROJECTION_WEIGHTS
        if not weights.is_file():
            raise AdapterError(f"{path} declares a linear projection but {weights} is missing",
                               hint="copy the whole checkpoint folder")
        try:
            proj.load_state_dict(load_file(str(weights)))
        except (RuntimeError, OSError) as exc:
            raise AdapterError(f"{weights} does not hold a {d_sum}->{d_apm} projection: {exc}") from exc
        except Exception as exc:
            from vheval.models._hf import bad_weights, is_safetensors_error

            if is_safetensors_error(exc):
                raise bad_weights([weights], exc) from None
            raise
    if card.get("digest") not in (None, projection_digest(proj)):
        raise AdapterError(f"{folder}: the projection weights do not match the digest in {path}",
                           hint="the files were modified; rebuild the checkpoint")
    return proj.eval()


def find_projection(sum_dir: Path | None, apm_dir: Path | None) -> tuple[Path | None, str]:
    """Where the pair's projection lives: ``(folder, "sum"|"apm")`` or ``(None, "none")``.

    A SUM trained through an APM carries the projection it was trained with; an APM trained on a
    frozen SUM's hidden states carries the one it learned. Both carrying one is ambiguous.

    Raises:
        ConfigError: both folders hold a projection.
    """
    found = [(d, role) for d, role in ((sum_dir, "sum"), (apm_dir, "apm"))
             if d is not None and (d / PROJECTION_CARD).is_file()]
    if len(found) == 2:
        raise ConfigError(
            f"both the SUM ({sum_dir}) and the APM ({apm_dir}) hold a latent projection "
            f"({PROJECTION_CARD}); which one maps this SUM into this APM is ambiguous",
            hint="remove the one that was not trained with this pair")
    return found[0] if found else (None, "none")


# -- SUM side ----------------------------------------------------------------------------------


def _sum_specials(model: Any, tokenizer: Any) -> set[int]:
    ids = {int(i) for i in getattr(tokenizer, "all_special_ids", []) or []}
    for source in (getattr(model, "config", None), getattr(model, "generation_config", None),
                   getattr(getattr(model, "config", None), "decoder", None),
                   getattr(getattr(model, "config", None), "text_config", None)):
        for name in ("bos_token_id", "eos_token_id", "pad_token_id", "decoder_start_token_id"):
            value = getattr(source, name, None) if source is not None else None
            if isinstance(value, int):
                ids.add(value)
    return ids


def caption_token_ids(sequences: Any, *, model: Any, tokenizer: Any) -> list[list[int]]:
    """The generated caption tokens of each ``generate`` row: leading start tokens dropped,
    cut at the first end/pad token, special tokens removed (what ``batch_decode(...,
    skip_special_tokens=True)`` shows as the caption)."""
    specials = _sum_specials(model, tokenizer)
    ends = {int(v) for v in (tokenizer.eos_token_id, tokenizer.pad_token_id) if v is not None}
    eos_cfg = getattr(getattr(model, "generation_config", None), "eos_token_id", None)
    if isinstance(eos_cfg, int):
        ends.add(eos_cfg)
    out = []
    for row in sequences:
        ids = [int(t) for t in row]
        # skip the decoder's start token(s), then stop at the first end token
        i = 0
        while i < len(ids) and ids[i] in specials and ids[i] not in ends:
            i += 1
        kept: list[int] = []
        for t in ids[i:]:
            if t in ends:
                break
            if t not in specials:
                kept.append(t)
        out.append(kept)
    return out


def _start_id(model: Any, tokenizer: Any, arch: str) -> int:
    cfg = model.config
    candidates: list[Any] = []
    if arch == "vision-encoder-decoder":
        candidates = [getattr(cfg, "decoder_start_token_id", None),
                      getattr(model.generation_config, "decoder_start_token_id", None)]
    text_cfg = getattr(cfg, "text_config", None)
    candidates += [getattr(text_cfg, "bos_token_id", None) if text_cfg is not None else None,
                   getattr(cfg, "bos_token_id", None), tokenizer.bos_token_id,
                   tokenizer.cls_token_id]
    for value in candidates:
        if isinstance(value, int):
            return value
    raise AdapterError(f"SUM {arch!r} has no start token id (bos/decoder_start)",
                       hint="set bos_token_id in its config")


def caption_hidden(arch: str, model: Any, tokenizer: Any, pixel_values: torch.Tensor,
                   tokens: Sequence[Sequence[int]]) -> tuple[torch.Tensor, torch.Tensor]:
    """``(hidden [B, T, d_sum], mask [B, T])``: the SUM decoder's last hidden state at the
    position of each caption token, teacher-forced over ``[start] + tokens`` (with gradient when
    grad is enabled). ``T`` is the longest caption (at least 1; mask 0 on padding).

    Raises:
        AdapterError: an architecture this coupling does not know.
    """
    import torch

    start = _start_id(model, tokenizer, arch)
    pad = tokenizer.pad_token_id if tokenizer.pad_token_id is not None else 0
    width = max([len(t) for t in tokens] + [1])
    ids = torch.full((len(tokens), width + 1), int(pad), dtype=torch.long)
    mask = torch.zeros((len(tokens), width + 1), dtype=torch.long)
    for i, t in enumerate(tokens):
        ids[i, : len(t) + 1] = torch.tensor([start, *t], dtype=torch.long)
        mask[i, : len(t) + 1] = 1
    ids, mask = ids.to(pixel_values.device), mask.to(pixel_values.device)
    if arch == "blip":
        image = model.vision_model(pixel_values=pixel_values)[0]
        out = model.text_decoder(input_ids=ids, attention_mask=mask, encoder_hidden_states=image,
                                 output_hidden_states=True, return_dict=True)
        hidden = out.hidden_states[-1]
    elif arch == "git":
        out = model(input_ids=ids, attention_mask=mask, pixel_values=pixel_values,
                    output_hidden_states=True, return_dict=True)
        hidden = out.hidden_states[-1][:, -ids.shape[1]:, :]  # GIT prepends the image tokens
    elif arch == "vision-encoder-decoder":
        out = model(pixel_values=pixel_values, decoder_input_ids=ids,
                    decoder_attention_mask=mask, output_hidden_states=True, return_dict=True)
        hidden = out.decoder_hidden_states[-1]
    else:
        raise AdapterError(f"latent coupling does not know SUM architecture {arch!r}",
                           hint="use blip, git or vision-encoder-decoder, or --coupling text")
    return hidden[:, 1:, :], mask[:, 1:]


def sum_width(model: Any) -> int:
    """The SUM decoder's hidden size."""
    cfg = model.config
    for sub in ("text_config", "decoder"):
        inner = getattr(cfg, sub, None)
        if inner is not None:
            size = getattr(inner, "hidden_size", None) or getattr(inner, "n_embd", None)
            if size:
                return int(size)
    return int(cfg.hidden_size)


def apm_width(model: Any) -> int:
    """The APM encoder's input-embedding width."""
    return int(model.get_input_embeddings().weight.shape[1])


# -- APM side ----------------------------------------------------------------------------------


def _specials(tokenizer: Any) -> tuple[list[int], list[int]]:
    """The special tokens the APM tokenizer puts before and after a text (``[CLS]``/``[SEP]``,
    ``<s>``/``</s>``, T5's ``</s>``), found by encoding a probe with and without them."""
    probe = "scene"
    full = list(tokenizer(probe)["input_ids"])
    raw = list(tokenizer(probe, add_special_tokens=False)["input_ids"])
    for i in range(len(full) - len(raw) + 1):
        if full[i : i + len(raw)] == raw:
            return full[:i], full[i + len(raw):]
    raise AdapterError("cannot locate the text inside the APM tokenizer's special tokens")


def template_parts(request: ActionRequest) -> tuple[str, str]:
    """The APM input text before and after the summary (the template of ``apm_input``)."""
    from dataclasses import replace

    text = apm_input(replace(request, summary=_MARK))
    before, _, after = text.partition(_MARK)
    return before.rstrip(), after.lstrip()


def apm_embeds(model: Any, tokenizer: Any, requests: Sequence[ActionRequest],
               latents: Sequence[torch.Tensor], *, max_length: int = 512
               ) -> tuple[torch.Tensor, torch.Tensor]:
    """``(inputs_embeds [B, L, d_apm], attention_mask [B, L])`` for the APM encoder: the
    template's token embeddings around each request's projected latent caption, right-padded
    (pad embeddings, mask 0), truncated at ``max_length`` like the text path."""
    import torch

    embed = model.get_input_embeddings()
    device = embed.weight.device
    pre, post = _specials(tokenizer)
    pad = tokenizer.pad_token_id if tokenizer.pad_token_id is not None else 0
    rows = []
    for req, lat in zip(requests, latents, strict=True):
        before, after = template_parts(req)
        left = pre + list(tokenizer(before, add_special_tokens=False)["input_ids"])
        right = list(tokenizer(after, add_special_tokens=False)["input_ids"]) + post
        parts = [embed(torch.tensor(left, dtype=torch.long, device=device)), lat.to(device),
                 embed(torch.tensor(right, dtype=torch.long, device=device))]
        rows.append(torch.cat(parts, dim=0)[:max_length])
    width = max(r.shape[0] for r in rows)
    pad_vec = embed(torch.tensor([int(pad)], dtype=torch.long, device=device))[0]
    out, mask = [], torch.zeros((len(rows), width), dtype=torch.long, device=device)
    for i, r in enumerate(rows):
        fill = pad_vec.expand(width - r.shape[0], -1)
        out.append(torch.cat([r, fill], dim=0))
        mask[i, : r.shape[0]] = 1
    return torch.stack(out), mask


def latent_vectors(projection: Any, hidden: torch.Tensor, mask: torch.Tensor
                   ) -> list[torch.Tensor]:
    """Projected hidden states per row, padding removed: ``[n_i, d_apm]`` each."""
    projected = projection(hidden)
    return [projected[i, : int(mask[i].sum())] for i in range(projected.shape[0])]


# -- the run-time pair -------------------------------------------------------------------------


@dataclass(slots=True)
class LatentCoupling:
    """A neural SUM and APM joined by the projection: ``predict`` maps (request, observation)
    pairs to program texts through the SUM's hidden states (the request's summary is ignored)."""

    summarizer: Any
    """An :class:`vheval.models.hf_sum.HFCaptioner`."""
    predictor: Any
    """An :class:`vheval.models.hf_apm.HFSeq2Seq`."""
    projection: Any
    """``torch.nn.Linear`` or ``Identity``."""
    projection_source: str
    """Where the projection came from: ``sum``, ``apm`` or ``identity`` (equal widths)."""

    def describe(self) -> dict[str, Any]:
        """Identity of the pair's latent path (manifest entry and cache-key part)."""
        return {"coupling": "latent", "projection": {
            "kind": _kind(self.projection), "d_sum": int(self.projection.d_sum),
            "d_apm": int(self.projection.d_apm), "source": self.projection_source,
            "digest": projection_digest(self.projection)}}

    def predict(self, items: Sequence[tuple[ActionRequest, Observation]]) -> list[str]:
        """Programs for each (request, observation): SUM decode -> hidden states -> projection
        -> APM (the APM's own decoding and grammar)."""
        import torch

        if not items:
            return []
        requests = [r for r, _ in items]
        sequences, pixels = self.summarizer.generate_ids([o for _, o in items])
        cap = self.summarizer
        tokens = caption_token_ids(sequences, model=cap.model, tokenizer=cap.tokenizer)
        with torch.inference_mode():
            hidden, mask = caption_hidden(cap.name, cap.model, cap.tokenizer, pixels, tokens)
            latents = latent_vectors(self.projection, hidden, mask)
            return list(self.predictor.predict_embeds(requests, latents))


def build_coupling(summarizer: Any, predictor: Any, *, projection: ProjectionKind = "auto"
                   ) -> LatentCoupling:
    """The latent pair for a run, with its projection (SUM folder, APM folder, or identity).

    Raises:
        ConfigError: a SUM or APM that has no hidden states (baselines, precomputed text), or
            different widths with no trained projection in either checkpoint.
    """
    from .hf_apm import HFSeq2Seq
    from .hf_sum import HFCaptioner

    if not isinstance(summarizer, HFCaptioner) or not isinstance(predictor, HFSeq2Seq):
        raise ConfigError(
            f"--coupling latent needs a neural SUM and APM (blip/git/vision-encoder-decoder -> "
            f"bart/t5/bert/roberta/hf); got {summarizer.name!r} -> {predictor.name!r}, "
            "which exchange text only",
            hint="use --coupling text with baselines")
    sum_dir, apm_dir = summarizer.checkpoint.path, predictor.checkpoint.path
    folder, source = find_projection(sum_dir, apm_dir)
    d_sum, d_apm = sum_width(summarizer.model), apm_width(predictor.model)
    if folder is not None:
        proj = load_projection(folder)
        if (proj.d_sum, proj.d_apm) != (d_sum, d_apm):
            raise ConfigError(
                f"the projection in {folder} maps {proj.d_sum}->{proj.d_apm}, but this SUM's "
                f"hidden size is {d_sum} and this APM's embedding size {d_apm}",
                hint="pair the SUM with the APM it was trained through")
    elif d_sum == d_apm:
        proj, source = make_projection(d_sum, d_apm, "identity"), "identity"
    else:
        raise ConfigError(
            f"--coupling latent: the SUM's hidden size ({d_sum}) differs from the APM's "
            f"embedding size ({d_apm}) and neither {sum_dir} nor {apm_dir} holds a trained "
            f"projection ({PROJECTION_CARD})",
            hint="train one: vheval train sum --objective il --apm NAME=APM --coupling latent")
    return LatentCoupling(summarizer, predictor, proj.to(summarizer.device).eval(), source)

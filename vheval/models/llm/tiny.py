"""A tiny chat LM (GPT-2 config, word-level tokenizer, a chat template) trained for seconds on
a benchmark's training programs, so that a real ``transformers serve`` can answer vheval's
prompts offline (tests, ``vheval bench llm``). Weights are a few hundred kB.

It is trained on exactly the chat text the ``vh-program`` prompt renders for each training
episode (with its reference summary), followed by the gold program: its replies are program
lines, often wrong, which is what the end-to-end test needs (parsing, execution, scoring).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vheval.data.episode import Episode

__all__ = ["CHAT_TEMPLATE", "build_tiny_chat_lm"]

#: plain "role: content" turns; the assistant's turn ends with ``</s>`` (the EOS token)
CHAT_TEMPLATE = (
    "{% for m in messages %}{{ m['role'] }}: {{ m['content'] }}"
    "{% if m['role'] == 'assistant' %} </s>{% endif %}\n{% endfor %}"
    "{% if add_generation_prompt %}assistant:{% endif %}"
)


def _examples(train: Sequence[Episode]) -> list[tuple[str, str]]:
    from vheval.models.types import ActionRequest

    from .prompts import TEMPLATES, pick_examples, render_messages

    template = TEMPLATES["vh-program"]
    out = []
    for ex, ep in zip(pick_examples(train, len(train), 0), sorted(train, key=lambda e: e.id),
                      strict=True):
        del ep
        request = ActionRequest("train", "env", ex.task_title, ex.description, ex.summary)
        out.append((_chat(render_messages(template, request)), ex.program))
    return out


def _chat(messages: Sequence[dict[str, str]]) -> str:
    from jinja2 import Environment

    return Environment().from_string(CHAT_TEMPLATE).render(messages=messages,
                                                           add_generation_prompt=True)


def build_tiny_chat_lm(train: Sequence[Episode], out_dir: str | Path, *, steps: int = 60,
                       seed: int = 0) -> Path:
    """Build, train (``steps`` AdamW steps over the training prompts + programs) and save the
    tiny chat LM into ``out_dir`` (config, safetensors, tokenizer with its chat template,
    generation config). Deterministic for a given ``seed``."""
    import importlib

    import torch

    tf: Any = importlib.import_module("transformers")  # untyped: its signatures vary

    from vheval.models.threads import apply_threads
    from vheval.models.tiny import train_tokenizer

    apply_threads()  # one thread by default: measured fastest on a shared machine

    pairs = _examples(train)
    tok: Any = train_tokenizer([p + " " + a for p, a in pairs])
    tok.chat_template = CHAT_TEMPLATE
    tok.model_max_length = 2048
    torch.manual_seed(seed)
    config = tf.GPT2Config(vocab_size=len(tok), n_embd=64, n_layer=2, n_head=2, n_inner=128,
                        n_positions=2048, bos_token_id=1, eos_token_id=2, pad_token_id=0)
    model: Any = tf.GPT2LMHeadModel(config)
    encoded = []
    for prompt, answer in pairs:
        ids = tok(prompt + " " + answer, add_special_tokens=False)["input_ids"] + [2]
        n_prompt = len(tok(prompt, add_special_tokens=False)["input_ids"])
        labels = [-100] * n_prompt + ids[n_prompt:]
        encoded.append((torch.tensor([ids]), torch.tensor([labels])))
    optim = torch.optim.AdamW(model.parameters(), lr=3e-3)
    model.train()
    rng = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        ids, labels = encoded[int(torch.randint(len(encoded), (1,), generator=rng))]
        loss = model(input_ids=ids, labels=labels).loss
        loss.backward()
        optim.step()
        optim.zero_grad()
    model.eval()
    model.generation_config = tf.GenerationConfig(bos_token_id=1, eos_token_id=2, pad_token_id=0,
                                               max_new_tokens=128, do_sample=False)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(out, safe_serialization=True)
    tok.save_pretrained(out)
    return out

"""Run in a subprocess with ``HF_HOME`` / ``HF_HUB_OFFLINE=1`` set (huggingface_hub reads them
at import): builds every registry name from the cache by its public id and reports, as JSON,
what vheval did: resolved folder, describe(), pixel tensors, generated token ids."""

from __future__ import annotations

import json
import sys
from typing import Any

from PIL import Image

from vheval.models import build_predictor, build_summarizer
from vheval.models.types import ActionRequest, Observation

SUMS = ("blip", "blip=Salesforce/blip-image-captioning-large", "git")
APMS = ("bart", "bart=facebook/bart-large", "t5", "t5=google-t5/t5-base", "bert", "roberta")


def _captured(model: Any) -> list[list[int]]:
    seen: list[list[int]] = []
    inner = model.generate

    def generate(*args: Any, **kwargs: Any) -> Any:
        out = inner(*args, **kwargs)
        seen.extend(out.tolist())
        return out

    model.generate = generate
    return seen


def main(out_path: str) -> None:
    report: dict[str, Any] = {}
    image = Image.new("RGB", (384, 288), (200, 100, 50))
    for spec in SUMS:
        sum_ = build_summarizer(spec)
        pixels = sum_.processor(images=[image], return_tensors="pt")["pixel_values"]
        seen = _captured(sum_.model)
        text = sum_.summarize([Observation("e1", 0, "first_person", image=image)])
        report[spec] = {"path": str(sum_.checkpoint.path), "describe": sum_.describe(),
                        "pixel_shape": list(pixels.shape),
                        "pixel_first": [float(pixels[0, c, 0, 0]) for c in range(3)],
                        "generated": seen, "text": text}
    request = ActionRequest("e1", "env1", "Wash cup", "Wash the cup.",
                            "I am in the kitchen. Near me: the sink.")
    for spec in APMS:
        apm = build_predictor(spec)
        seen = _captured(apm.model)
        text = apm.predict([request])
        report[spec] = {"path": str(apm.checkpoint.path), "describe": apm.describe(),
                        "generated": seen, "text": text,
                        "warm_start": apm.warm_start,
                        "no_repeat": apm.model.generation_config.no_repeat_ngram_size}
    with open(out_path, "w", encoding="utf-8") as fh:
        json.dump(report, fh)


if __name__ == "__main__":
    main(sys.argv[1])

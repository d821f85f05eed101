"""Peak RSS of each large-size architecture (random weights, real config): build it, then one
batch of 8 inputs through ``generate`` (8 new tokens), in a fresh process per model.

    python scripts/large_peak_rss.py MODEL      # blip | git | bart | t5 | bert

Prints the model's parameter count and the process's peak RSS (MB). Timing is not the point
(``vheval bench models --size large`` times them); memory planning is.
"""

from __future__ import annotations

import resource
import sys


def main() -> None:
    import torch

    from vheval.bench.models import _build, _demo_inputs, _processor
    from vheval.models.hub_configs import repos_for
    from vheval.models.prompt import apm_input

    name = sys.argv[1]
    torch.set_num_threads(1)
    reqs, gold, summaries, obs = _demo_inputs()
    corpus = [*gold, *summaries, *(r.task_title + " " + r.description for r in reqs)]
    spec = next(s for s in repos_for("large") if s.arch == name)
    torch.manual_seed(0)
    model, tok = _build(spec, corpus, "cpu", torch.float32)
    model.generation_config.min_new_tokens = 8
    with torch.inference_mode():
        if spec.processor is not None:
            images = [o.image.convert("RGB") for o in obs[:8]]
            pixels = _processor(spec)(images=images, return_tensors="pt")["pixel_values"]
            model.generate(pixel_values=pixels, max_new_tokens=8, do_sample=False, num_beams=1)
        else:
            enc = tok([apm_input(r) for r in reqs[:8]], padding=True, return_tensors="pt",
                      return_token_type_ids=False)
            model.generate(**enc, max_new_tokens=8, do_sample=False, num_beams=1)
    params = sum(p.numel() for p in model.parameters())
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{spec.repo} ({name}, large): {params / 1e6:.0f} M parameters, peak RSS {peak:.0f} MB")


if __name__ == "__main__":
    main()

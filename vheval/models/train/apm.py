"""``vheval train apm``: fine-tune an APM by imitation or REINFORCE on a benchmark's train split.

Data: :func:`split_episodes` (novel tasks never trained on, a held-out in-distribution set for
validation), :func:`apm_examples` (oracle or reference summaries, the inference input template).
Model: ``--init tiny`` builds a tiny checkpoint (:mod:`vheval.models.tiny`) whose tokenizer is
trained on the training pairs plus the object classes of every scene (scene contents, not gold
programs, so held-out scenes' objects can be named); ``--init DIR`` continues from a checkpoint
(REINFORCE starts from the imitation checkpoint). Output: ``save_pretrained`` folder
(safetensors) + tokenizer + :data:`~vheval.models.train.card.CARD_FILE`.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from vheval.errors import ConfigError

from .card import read_card, versions, write_card
from .data import (
    ApmExample,
    EpisodeSplits,
    SummarySource,
    TargetMode,
    apm_examples,
    data_hash,
    scene_classes,
    split_episodes,
)
from .evaluate import EpisodeContext, episode_contexts, score_programs
from .grammar import (
    DecodingGrammar,
    arities_from_programs,
    navigation_verbs_from_programs,
)
from .grammars import build_grammar, generation_budget, grammar_from_card
from .imitation import ImitationConfig, imitation_step_fn, predict_programs, validation_loss
from .loop import LoopConfig, LoopResult, StepOutput, run_loop
from .reinforce import ReinforceConfig, RewardKind, interpreter_reward, reinforce_step_fn
from .token_grammar import GRAMMAR_VERSION, ids_from_programs

if TYPE_CHECKING:
    from vheval.data.episode import Episode

__all__ = [
    "APM_ARCHS",
    "IL_DEFAULTS",
    "RL_DEFAULTS",
    "ApmMode",
    "ApmTrainSettings",
    "Objective",
    "TrainReport",
    "apm_settings",
    "build_grammar",
    "generation_budget",
    "grammar_from_card",
    "load_apm",
    "train_apm",
    "untie_output_embeddings",
]

APM_ARCHS = ("bart", "t5", "bert", "roberta")
Objective = Literal["il", "reinforce"]
#: APM training targets: whole programs, next steps (closed loop), or both pair kinds together
#: (imitation only; validation and decoding stay in program mode)
ApmMode = Literal["program", "next_step", "both"]
_CLASSES = {"bart": "BartForConditionalGeneration", "t5": "T5ForConditionalGeneration",
            "bert": "EncoderDecoderModel", "roberta": "EncoderDecoderModel"}
_VERBS = ("WALK", "RUN", "GRAB", "PUTBACK", "PUTIN", "OPEN", "CLOSE", "SWITCHON", "SWITCHOFF",
          "SIT", "STANDUP", "LOOKAT", "TURNTO", "FIND", "DRINK", "READ", "WATCH", "PUTON",
          "PUTOFF", "TYPE", "PUSH", "PULL", "TOUCH", "WASH", "RINSE", "SCRUB", "POUR", "LIE",
          "SLEEP", "WAKEUP", "POINTAT", "DROP", "GREET", "MOVE", "PLUGIN", "PLUGOUT", "CUT", "EAT",
          "PUTOBJBACK", "WIPE", "RELEASE", "SQUEEZE", "END")


@dataclass(frozen=True, slots=True)
class ApmTrainSettings:
    """Everything ``vheval train apm`` takes (recorded in the card)."""

    out: Path
    """Output folder (checkpoint, tokenizer, card, resumable state)."""
    arch: str = "bart"
    """``bart``, ``t5``, ``bert`` (bert2bert) or ``roberta`` (roberta2roberta)."""
    init: str = "tiny"
    """``tiny`` (random tiny model) or a checkpoint folder (e.g. the imitation output)."""
    objective: Objective = "il"
    """``il`` (cross-entropy on gold programs) or ``reinforce`` (interpreter rewards)."""
    benchmark: str = "demo"
    """Benchmark name for :func:`vheval.data.load_benchmark`."""
    data: Path | None = None
    """Data root for the benchmark (None: the embedded demo / default root)."""
    summaries: SummarySource = "oracle"
    """Summary in the APM input: ``oracle`` (from the graph) or ``reference``."""
    mode: ApmMode = "program"
    """``program`` (whole program, open loop), ``next_step`` (closed loop) or ``both`` (the
    program pairs plus the next-step pairs of the same episodes; decoded as programs)."""
    reward: RewardKind = "exec"
    """REINFORCE reward: ``exec``, ``success`` or ``gcr``."""
    grammar: bool = True
    """Grammar-constrained decoding (scene objects only) for sampling and validation."""
    reached_rule: bool = True
    """Grammar: non-navigation verbs act only on objects an earlier step named."""
    tokenizer: str | None = None
    """Tokenizer family of a ``--init tiny`` model (:data:`vheval.models.tokenizers.FAMILIES`;
    None: ``word``); with a checkpoint init, None or the checkpoint's own family."""
    vocab_size: int = 2000
    """Vocabulary size of a sub-word tokenizer trained for ``--init tiny``."""
    untie_embeddings: bool = True
    """Give the output layer its own weights instead of sharing the input embeddings: with
    tied weights every input-only word (task words) is pushed towards the same "never
    predicted" direction, the encoder's input loses its identity and the model collapses to
    one program (measured in docs/design/training.md)."""
    val_fraction: float = 0.25
    """Share of in-distribution episodes held out for validation."""
    split_seed: int = 0
    """Seed of the held-out selection."""
    loop: LoopConfig = field(default_factory=LoopConfig)
    """Optimiser settings."""
    imitation: ImitationConfig = field(default_factory=ImitationConfig)
    """Imitation settings (``objective == "il"``)."""
    reinforce: ReinforceConfig = field(default_factory=ReinforceConfig)
    """REINFORCE settings (``objective == "reinforce"``)."""

    def __post_init__(self) -> None:
        if self.arch not in APM_ARCHS:
            raise ConfigError(f"unknown APM architecture {self.arch!r}",
                              hint=f"choose one of: {', '.join(APM_ARCHS)}")
        if self.objective not in ("il", "reinforce"):
            raise ConfigError(f"objective must be il or reinforce, got {self.objective!r}")
        from vheval.models.tokenizers import FAMILIES

        if self.tokenizer is not None and self.tokenizer not in FAMILIES:
            raise ConfigError(f"unknown tokenizer family {self.tokenizer!r}",
                              hint=f"choose one of: {', '.join(FAMILIES)}")
        if self.objective == "reinforce" and self.mode != "program":
            raise ConfigError("REINFORCE trains whole programs (--mode program): the interpreter "
                              "rewards a complete program")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (paths as strings)."""
        d = asdict(self)
        d["out"] = str(self.out)
        d["data"] = None if self.data is None else str(self.data)
        return d


@dataclass(frozen=True, slots=True)
class TrainReport:
    """What a finished training run reports."""

    out: Path
    """The checkpoint folder."""
    card: dict[str, Any]
    """The card as written."""
    validation: dict[str, float]
    """Final validation metrics (held-out episodes)."""
    loop: LoopResult
    """Curve and timings."""


#: measured defaults on the demo (docs/design/training.md): imitation from scratch, REINFORCE
#: fine-tuning from the imitation checkpoint
IL_DEFAULTS = {"steps": 400, "lr": 3e-3, "warmup_steps": 20, "batch_size": 16}
RL_DEFAULTS = {"steps": 150, "lr": 5e-4, "warmup_steps": 0, "batch_size": 8}


def apm_settings(
    out: Path,
    *,
    arch: str = "bart",
    init: str = "tiny",
    objective: str = "il",
    benchmark: str = "demo",
    data: Path | None = None,
    summaries: str = "oracle",
    mode: str = "program",
    reward: str = "exec",
    baseline: str = "greedy",
    samples: int = 4,
    sampling: str = "sample",
    steps: int | None = None,
    lr: float | None = None,
    batch_size: int | None = None,
    seed: int = 0,
    label_smoothing: float = 0.1,
    il_weight: float = 0.0,
    grammar: bool = True,
    reached_rule: bool = True,
    threads: int | None = 1,
    tokenizer: str | None = None,
    vocab_size: int = 2000,
) -> ApmTrainSettings:
    """Settings from CLI-style options; unset ``steps``/``lr``/``batch_size`` take the measured
    defaults of the objective. ``baseline`` accepts ``beam-mean`` for ``mean``.

    Raises:
        ConfigError: an invalid choice.
    """
    defaults = IL_DEFAULTS if objective == "il" else RL_DEFAULTS
    loop = LoopConfig(steps=int(defaults["steps"] if steps is None else steps), lr=float(defaults["lr"] if lr is None else lr),
                      warmup_steps=int(defaults["warmup_steps"]), seed=seed, threads=threads,
                      log_every=10, checkpoint_every=50)
    bs = int(defaults["batch_size"] if batch_size is None else batch_size)
    base = {"beam-mean": "mean", "mean": "mean", "greedy": "greedy"}.get(baseline)
    if base is None:
        raise ConfigError(f"baseline must be greedy or beam-mean, got {baseline!r}")
    if sampling not in ("sample", "beam"):
        raise ConfigError(f"sampling must be sample or beam, got {sampling!r}")
    if summaries not in ("oracle", "reference"):
        raise ConfigError(f"summaries must be oracle or reference, got {summaries!r}")
    if mode not in ("program", "next_step", "both"):
        raise ConfigError(f"mode must be program, next_step or both, got {mode!r}")
    if reward not in ("exec", "success", "gcr"):
        raise ConfigError(f"reward must be exec, success or gcr, got {reward!r}")
    return ApmTrainSettings(
        out=out, arch=arch, init=init, objective=objective,  # type: ignore[arg-type]
        benchmark=benchmark, data=data, summaries=summaries,  # type: ignore[arg-type]
        mode=mode, reward=reward, grammar=grammar,  # type: ignore[arg-type]
        reached_rule=reached_rule, loop=loop, tokenizer=tokenizer, vocab_size=vocab_size,
        imitation=ImitationConfig(batch_size=bs, label_smoothing=label_smoothing),
        reinforce=ReinforceConfig(batch_size=bs, samples=samples,
                                  strategy=sampling,  # type: ignore[arg-type]
                                  baseline=base, il_weight=il_weight),  # type: ignore[arg-type]
    )


def untie_output_embeddings(model: Any) -> bool:
    """Give every tied weight (output layer, encoder/decoder input embeddings) its own copy
    and record ``tie_word_embeddings=False`` in the configs, so that ``from_pretrained`` loads
    each from the checkpoint (returns True when anything was tied).

    With transformers 5, BART/T5 tie the encoder and decoder embeddings to ``shared`` only
    while ``tie_word_embeddings`` is set, so un-tying just the output layer would leave the
    reloaded encoder embeddings uninitialised: all copies are made explicit instead.
    """
    import torch

    groups: dict[int, list[str]] = {}
    for name, param in model.named_parameters(remove_duplicate=False):
        groups.setdefault(param.data_ptr(), []).append(name)
    changed = False
    for names in groups.values():
        source = model.get_parameter(names[0])
        for name in names[1:]:
            owner, _, attr = name.rpartition(".")
            module = model.get_submodule(owner) if owner else model
            setattr(module, attr, torch.nn.Parameter(source.detach().clone()))
            changed = True
    if changed:
        for cfg in (model.config, getattr(model.config, "encoder", None),
                    getattr(model.config, "decoder", None)):
            if cfg is not None:
                cfg.tie_word_embeddings = False
    return changed


def load_apm(arch: str, folder: str | Path) -> tuple[Any, Any]:
    """``(model, tokenizer)`` from a local safetensors checkpoint folder (offline).

    Raises:
        ConfigError: unknown architecture.
        AdapterError: missing folder or weights (via :func:`resolve_checkpoint`).
    """
    import transformers

    from vheval.models.checkpoint import resolve_checkpoint

    if arch not in _CLASSES:
        raise ConfigError(f"unknown APM architecture {arch!r}")
    ckpt = resolve_checkpoint(arch, str(folder), role="apm")
    cls = getattr(transformers, _CLASSES[arch])
    model = cls.from_pretrained(str(ckpt.path), local_files_only=True, use_safetensors=True)
    tokenizer = transformers.AutoTokenizer.from_pretrained(str(ckpt.path), local_files_only=True)
    return model, tokenizer


def _tokenizer_texts(train: Sequence[ApmExample], graphs: Sequence[Mapping[str, Any]]) -> list[str]:
    objects = sorted({c for g in graphs for c in scene_classes(g)})
    return ([e.source for e in train] + [e.target for e in train]
            + [" ".join(f"<{c}>" for c in objects), " ".join(f"[{v}]" for v in _VERBS)])


def _load_episodes(settings: ApmTrainSettings) -> Sequence[Episode]:
    from vheval.data import load_benchmark

    return load_benchmark(settings.benchmark, data=settings.data).episodes


def train_apm(
    settings: ApmTrainSettings,
    *,
    episodes: Sequence[Episode] | None = None,
    graph_of: Callable[[Episode], Mapping[str, Any]] | None = None,
    progress: bool = True,
    summary_of: Callable[[Episode], str] | None = None,
    card_extra: Mapping[str, Any] | None = None,
) -> TrainReport:
    """Train an APM and write checkpoint + card to ``settings.out``; resumes when interrupted.

    Args:
        settings: what to train.
        episodes: the benchmark's episodes (default: :func:`vheval.data.load_benchmark`).
        graph_of: episode -> initial graph (default: :func:`vheval.data.load_graph`).
        progress: show the progress bar.
        summary_of: episode -> the summary in its APM input, instead of ``settings.summaries``
            (``vheval train apm --sum``: a frozen SUM's captions, :mod:`.apm_on_sum`).
        card_extra: more card fields (what ``summary_of`` is), also part of the resume
            fingerprint.

    Raises:
        ConfigError: bad settings, no training pairs, or ``out`` holding another run's state.
        TrainingDiverged: NaN/inf loss.
    """
    import torch

    t0 = time.perf_counter()
    if settings.loop.threads:
        torch.set_num_threads(settings.loop.threads)
    if graph_of is None:
        from vheval.data import load_graph

        def graph_of(e: Episode) -> Mapping[str, Any]:
            return load_graph(e.graph)

    all_eps = list(episodes if episodes is not None else _load_episodes(settings))
    splits = split_episodes(all_eps, val_fraction=settings.val_fraction, seed=settings.split_seed)
    if not splits.train:
        raise ConfigError("the benchmark has no in-distribution episodes to train on")
    train = _pairs(settings, splits.train, graph_of, summary_of)
    val = _pairs(settings, splits.val, graph_of, summary_of)
    val_programs = (val if settings.mode == "program" else
                    apm_examples(splits.val, summaries=settings.summaries, graph_of=graph_of,
                                 summary_of=summary_of))
    decode_mode: TargetMode = "next_step" if settings.mode == "next_step" else "program"
    # arities and navigation verbs from the targets decoded (programs, or the next steps)
    grammar_targets = [e.target for e in (
        train if settings.mode != "both"
        else apm_examples(splits.train, summaries=settings.summaries, graph_of=graph_of,
                          summary_of=summary_of))]
    from vheval.models.tokenizers import family_of

    model, tokenizer, init_info = _init_model(settings, train, [graph_of(e) for e in all_eps])
    if settings.untie_embeddings:
        untie_output_embeddings(model)
    vocab_size = int(model.get_output_embeddings().weight.shape[0])
    scene_objects = sorted({o for e in train for o in e.objects})
    grammar = (build_grammar(tokenizer, vocab_size, grammar_targets, mode=decode_mode,
                             reached=settings.reached_rule, objects=scene_objects)
               if settings.grammar else None)
    val_ctx = episode_contexts(splits.val, graph_of)
    budget = generation_budget(tokenizer, grammar_targets)

    def evaluate() -> dict[str, float]:
        metrics = {"val_loss": validation_loss(model, tokenizer, val, settings.imitation)} \
            if val else {}
        if decode_mode == "program" and val_programs:
            programs = predict_programs(model, tokenizer, val_programs, grammar=grammar,
                                        max_new_tokens=budget)
            metrics.update(score_programs(val_programs, programs, val_ctx))
        return metrics

    step_fn = _step_fn(settings, model, tokenizer, train, splits, graph_of, grammar, budget)
    fingerprint = {"settings": {k: v for k, v in settings.to_dict().items() if k != "out"},
                   "data": data_hash(train), "init": init_info,
                   **({"extra": dict(card_extra)} if card_extra else {})}
    result = run_loop(model, step_fn, settings.loop, out=settings.out, fingerprint=fingerprint,
                      evaluate=evaluate if (val or val_programs) else None, progress=progress,
                      description=f"train apm {settings.arch} {settings.objective}")
    final = result.final_validation
    model.save_pretrained(settings.out, safe_serialization=True)
    tokenizer.save_pretrained(settings.out)
    card = {
        "kind": "apm",
        "arch": settings.arch,
        "objective": settings.objective,
        "regime": "fine-tuned",
        "init": init_info,
        "settings": settings.to_dict(),
        "seed": settings.loop.seed,
        "data": {"benchmark": settings.benchmark, "hash": data_hash(train),
                 "n_train": len(train), "n_val": len(val), "summaries": settings.summaries,
                 "mode": settings.mode, "train_episodes": [e.id for e in splits.train],
                 "val_episodes": [e.id for e in splits.val],
                 "novel_episodes_excluded": len(splits.novel) + len(splits.test_novel),
                 "split": splits.record()},
        "tokenizer": {"family": family_of(tokenizer), "vocab_size": len(tokenizer)},
        "decoding": {"grammar": grammar is not None, "scene_objects": "graph",
                     "grammar_version": GRAMMAR_VERSION,
                     "ids": list(ids_from_programs(grammar_targets)),
                     "objects": sorted(grammar.objects) if grammar is not None else None,
                     "arities": arities_from_programs(grammar_targets),
                     "navigation_verbs": sorted(navigation_verbs_from_programs(
                         grammar_targets)) if settings.reached_rule else None,
                     "max_steps": 1 if decode_mode == "next_step" else None,
                     "strategy": "greedy", "max_new_tokens": budget},
        "curve": result.curve,
        "validation": result.validation,
        "final_validation": final,
        "resumed_from_step": result.resumed_from,
        "elapsed_s": round(time.perf_counter() - t0, 2),
        "versions": versions(),
        **dict(card_extra or {}),
    }
    write_card(settings.out, card)
    return TrainReport(settings.out, card, final, result)


def _pairs(settings: ApmTrainSettings, episodes: Sequence[Episode],
           graph_of: Callable[[Episode], Mapping[str, Any]],
           summary_of: Callable[[Episode], str] | None = None) -> list[ApmExample]:
    """The training (or validation) pairs of ``settings.mode`` for ``episodes``."""
    modes: tuple[TargetMode, ...] = (("program", "next_step") if settings.mode == "both"
                                     else (settings.mode,))
    return [ex for m in modes
            for ex in apm_examples(episodes, summaries=settings.summaries, mode=m,
                                   graph_of=graph_of, summary_of=summary_of)]


def _init_model(settings: ApmTrainSettings, train: Sequence[ApmExample],
                graphs: Sequence[Mapping[str, Any]]) -> tuple[Any, Any, dict[str, Any]]:
    if settings.init != "tiny":
        model, tokenizer = load_apm(settings.arch, settings.init)
        card = read_card(settings.init) or {}
        info = {"checkpoint": str(settings.init), "objective": card.get("objective"),
                "data_hash": (card.get("data") or {}).get("hash")}
        from vheval.models.tokenizers import family_of

        if settings.tokenizer is not None and settings.tokenizer != family_of(tokenizer):
            raise ConfigError(f"--tokenizer {settings.tokenizer} but {settings.init} has a "
                              f"{family_of(tokenizer)} tokenizer",
                              hint="a checkpoint keeps its tokenizer: leave --tokenizer out")
        return model, tokenizer, info
    from vheval.models.tiny import build_tiny

    with tempfile.TemporaryDirectory(prefix="vheval-tiny-") as tmp:
        family = settings.tokenizer or "word"
        folder = build_tiny(settings.arch, Path(tmp), texts=_tokenizer_texts(train, graphs),
                            seed=settings.loop.seed, tokenizer=family,
                            vocab_size=settings.vocab_size)
        model, tokenizer = load_apm(settings.arch, folder)
    tiny: dict[str, Any] = {"checkpoint": "tiny", "seed": settings.loop.seed}
    if family != "word":  # word-level cards stay as they were
        tiny["tokenizer"] = {"family": family, "vocab_size": settings.vocab_size}
    return model, tokenizer, tiny


def _step_fn(settings: ApmTrainSettings, model: Any, tokenizer: Any,
             train: Sequence[ApmExample], splits: EpisodeSplits,
             graph_of: Callable[[Episode], Mapping[str, Any]],
             grammar: DecodingGrammar | None, budget: int) -> Callable[[int], StepOutput]:
    if settings.objective == "il":
        return imitation_step_fn(model, tokenizer, train, settings.imitation,
                                 seed=settings.loop.seed)
    contexts: Mapping[str, EpisodeContext] = episode_contexts(splits.train, graph_of)
    reward = interpreter_reward(settings.reward, contexts)
    config = replace(settings.reinforce, max_new_tokens=max(settings.reinforce.max_new_tokens,
                                                           budget))
    return reinforce_step_fn(model, tokenizer, train, reward, config,
                             seed=settings.loop.seed, grammar=grammar)

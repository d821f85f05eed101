"""``RunConfig``: every setting of one ``vheval run``, validated before any work starts.

A config comes from defaults, then a TOML file (``--config run.toml``), then command-line flags,
each overriding the previous one. Everything that changes results is part of
:meth:`RunConfig.identity`, whose hash names the run directory and guards resume.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Literal

from vheval.errors import ConfigError
from vheval.models.llm.settings import LLMSettings
from vheval.seeds import check_seeds
from vheval.tomlfile import read_toml

__all__ = ["DEFAULT_METRICS", "VIEWS", "Mode", "RunConfig", "SplitChoice"]

Mode = Literal["open", "closed"]
SplitChoice = Literal["in-distribution", "novel", "all"]
Device = Literal["auto", "cpu", "cuda"]
EvalSet = Literal["held-out", "test", "validation", "all"]

MODES: tuple[str, ...] = ("open", "closed")
SPLITS: tuple[str, ...] = ("in-distribution", "novel", "all")
DEVICES: tuple[str, ...] = ("auto", "cpu", "cuda")
EVAL_SETS: tuple[str, ...] = ("held-out", "test", "validation", "all")
VIEWS: tuple[str, ...] = ("auto", "first-person", "front-person")
DEFAULT_METRICS: tuple[str, ...] = (
    "Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "METEOR", "ROUGE_L", "CIDEr", "SPICE",
)
_METRIC_ALIASES = {"bleu": ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4")}

#: fields that do not change what a run computes (kept out of the identity hash). ``limit``
#: changes which episodes a run directory holds, so it is part of the identity.
#: the embedded default: checkpoints shipped in ``checkpoints/`` (``scripts/build_checkpoints.sh``)
DEFAULT_SUM = "blip=bundled:sum-blip"
DEFAULT_APM = "bart=bundled:apm-bart-reinforce"

_NON_IDENTITY = frozenset({"output", "cache", "name", "batch_size", "progress", "threads"})
#: settings added after runs were published: part of the identity only when set, so the hashes
#: (and directory names) of existing runs do not change
_NEW_IF_SET = frozenset({"benchmarks", "llm"})


@dataclass(frozen=True, slots=True)
class RunConfig:
    """The settings of one run (the ``vheval run`` flags; a TOML file may hold the same keys)."""

    benchmark: str = "demo"
    """Benchmark name (``demo``, ``vh7``) passed to ``vheval.data.load_benchmark``."""
    data: Path | None = None
    """Data root (dir/zip/tar) a built benchmark must come from; None = not checked. It must
    exist, and the embedded demo refuses it (it reads none)."""
    benchmarks: Path | None = None
    """Folder of built benchmarks (``vheval data build --out``); None = ``$VHEVAL_BENCHMARKS``
    or ``benchmarks/`` in the user data dir (:func:`vheval.paths.benchmarks_dir`)."""
    envs: tuple[str, ...] | None = None
    """Environment ids to run (``("env1", "env2")``); None = all of the benchmark's."""
    split: SplitChoice = "all"
    """Which episodes: in-distribution, novel or all."""
    eval_set: EvalSet = "held-out"
    """``held-out``: only episodes no APM was fitted on (the held-out in-distribution episodes of
    ``split_episodes`` plus novel tasks) = ``validation`` + ``test``; ``test``: the test
    partition the tables report; ``validation``: the partition settings are chosen on;
    ``all``: every episode (records say which were seen)."""
    sum: str = DEFAULT_SUM
    """SUM spec: a registry name or ``name=CHECKPOINT_DIR`` (default: the bundled tiny BLIP
    fine-tuned on the demo)."""
    apm: str = DEFAULT_APM
    """APM spec: a registry name or ``name=CHECKPOINT_DIR`` (default: the bundled tiny BART,
    imitation then REINFORCE on the demo)."""
    mode: Mode = "open"
    """Rollout mode: open loop (one observation, whole program) or closed loop (step by step)."""
    view: str = "auto"
    """Camera view rendered for the SUM (``auto``, ``first-person``, ``front-person``)."""
    seeds: tuple[int, ...] = (0,)
    """Seeds; each (episode, seed) pair is one record. Sampling adapters use the seed."""
    batch_size: int = 16
    """Episodes per model call."""
    num_beams: int = 1
    """Beam width for the neural adapters (1 = greedy)."""
    device: Device = "cpu"
    """Torch device for neural adapters. ``auto`` is resolved here, to ``cuda`` when torch sees
    one, else ``cpu`` (:func:`vheval.models.devices.resolve_device`), so the identity and the
    manifest hold the device that ran. The default stays ``cpu``: published CPU results then
    reproduce bit for bit on any machine."""
    dtype: str = "float32"
    """Weights' precision for neural adapters: ``float32``, ``bfloat16`` or ``float16`` (GPU only:
    refused on CPU, :data:`vheval.models.devices.CPU_REFUSED`). Reduced precision changes the
    outputs; it is part of the identity and the cache key."""
    limit: int | None = None
    """Run only the first N selected episodes (quick checks)."""
    output: Path | None = None
    """Run directory; None = ``runs/<auto-name>`` (deterministic, so a rerun resumes)."""
    cache: bool = True
    """Use the SQLite cache of model outputs."""
    objective: str | None = None
    """Label: training objective of the APM (``il``, ``reinforce``, ``none``); None = from the
    APM checkpoint's training card (see ``vheval.pipeline.labels``)."""
    regime: str | None = None
    """Label: ``fine-tuned`` or ``zero-shot``; None = from the APM checkpoint's training card."""
    name: str | None = None
    """Run name shown in reports; None = the run directory's name."""
    observations: Path | None = None
    """Pre-rendered observations manifest (JSONL ``episode_id, step, view, image``)."""
    max_steps: int = 30
    """Closed loop: most actions per episode."""
    max_output_chars: int = 16384
    """Model outputs longer than this are truncated (recorded) before parsing."""
    semantics: str = "vh-dataset"
    """Interpreter semantics profile."""
    id_mode: str = "class"
    """How a predicted ``(N)`` is read: ``class`` (default: models write instance numbers, the
    N-th ``<name>`` grounded by class) or ``node`` (graph node N, the reference's reading)."""
    metrics: tuple[str, ...] = DEFAULT_METRICS
    """Text metrics written to scores.json (SPICE is null when unavailable)."""
    allow_pickle: bool = False
    """Allow non-safetensors checkpoints."""
    trust_remote_code: bool = False
    """Allow checkpoints that ship their own code."""
    save_observations: bool = True
    """Write the initial observation of each episode as a PNG into the run directory."""
    progress: bool = True
    """Show a progress bar (never part of the identity)."""
    threads: int | None = None
    """Torch CPU threads for neural adapters (None: ``$VHEVAL_THREADS`` or the measured default 1;
    0: torch's own choice)."""
    coupling: str = "text"
    """How the APM reads the SUM: ``text`` (the caption) or ``latent`` (the SUM's projected
    decoder hidden states as the APM's input embeddings; :mod:`vheval.models.latent`)."""
    llm: LLMSettings | None = None
    """``--apm openai=MODEL``: endpoint, prompt, decoding, concurrency and budgets (a TOML
    ``[llm]`` table); filled with the defaults for that APM, refused for any other. Only
    :meth:`LLMSettings.identity` is part of the run's identity."""
    cider_scope: str = "split"
    """CIDEr's IDF scope: ``split`` (document frequencies over the whole evaluated split, each
    cell the mean of its episodes) or ``env`` (each cell's own references, per environment; n/a
    below ``MIN_IDF_DOCUMENTS`` episodes). :mod:`vheval.pipeline.cider_scope`."""

    def __post_init__(self) -> None:
        # direct construction may pass str paths or lists: normalise to the declared types
        for key in ("data", "benchmarks", "output", "observations"):
            value = getattr(self, key)
            if isinstance(value, str):
                object.__setattr__(self, key, Path(value).expanduser())
        for key in ("envs", "seeds", "metrics"):
            value = getattr(self, key)
            if isinstance(value, list):
                object.__setattr__(self, key, tuple(value))
        _check_choice("split", self.split, SPLITS)
        _check_choice("mode", self.mode, MODES)
        _check_choice("device", self.device, DEVICES)
        if self.device == "auto":
            from vheval.models.devices import resolve_device

            object.__setattr__(self, "device", resolve_device("auto"))
        from vheval.models.devices import check_dtype

        check_dtype(self.dtype, self.device)
        if self.dtype != "float32" and self.coupling == "latent":
            raise ConfigError(f"--dtype {self.dtype} with --coupling latent is not supported",
                              hint="use --dtype float32 with the latent coupling")
        _check_choice("eval_set", self.eval_set, EVAL_SETS)
        _check_choice("view", self.view, VIEWS)
        _check_choice("id_mode", self.id_mode, ("class", "node"))
        _check_choice("coupling", self.coupling, ("text", "latent"))
        from vheval.pipeline.cider_scope import CIDER_SCOPES

        _check_choice("cider_scope", self.cider_scope, CIDER_SCOPES)
        for key in ("batch_size", "num_beams", "max_steps", "max_output_chars"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{key} must be a positive integer, got {value!r}")
        if self.threads is not None and (isinstance(self.threads, bool) or self.threads < 0):
            raise ConfigError(f"threads must be a non-negative integer, got {self.threads!r}")
        if self.limit is not None and (isinstance(self.limit, bool) or self.limit < 1):
            raise ConfigError(f"limit must be a positive integer, got {self.limit!r}")
        check_seeds(self.seeds)
        from vheval.env.semantics import get_semantics

        get_semantics(self.semantics)  # unknown profile: ConfigError naming the known ones
        if self.envs is not None and not self.envs:
            raise ConfigError("envs must name at least one environment, got an empty list")
        for key in ("sum", "apm"):
            spec = getattr(self, key)
            if not isinstance(spec, str) or not spec.strip() or spec.startswith("="):
                raise ConfigError(f"--{key} must be a model name or NAME=PATH, got {spec!r}")
        self._check_llm()
        if not self.metrics:
            raise ConfigError("metrics must name at least one metric")
        unknown = [m for m in self.metrics if m not in DEFAULT_METRICS]
        if unknown:
            raise ConfigError(
                f"unknown metric(s) {', '.join(unknown)}",
                hint=f"choose from {', '.join(DEFAULT_METRICS)} (or Bleu for all four)",
            )

    def _check_llm(self) -> None:
        """LLM settings go with ``--apm openai=...`` only; there they default and resolve."""
        if isinstance(self.llm, Mapping):
            object.__setattr__(self, "llm", LLMSettings.from_mapping(self.llm))
        is_llm = self.apm.partition("=")[0].strip().lower() == "openai"
        if is_llm:
            object.__setattr__(self, "llm", (self.llm or LLMSettings()).resolved())
        elif self.llm is not None and not self.llm.is_default():
            raise ConfigError(
                f"LLM settings (--base-url, --prompt, --temperature, --max-concurrency...) are "
                f"only read by --apm openai=MODEL, not by --apm {self.apm}",
                hint="drop them, or use --apm openai=MODEL")
        else:
            object.__setattr__(self, "llm", None)

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any], *, source: str = "flags") -> RunConfig:
        """Build a config from loose values (TOML table or CLI strings), coercing each field.

        Raises:
            ConfigError: an unknown key (named, with ``source``) or a value of the wrong type.
        """
        known = {f.name: f for f in fields(cls)}
        values: dict[str, Any] = {}
        for key, value in raw.items():
            name = key.replace("-", "_")
            if name == "no_cache":  # checked as a boolean first: not "false" is False
                try:
                    name, value = "cache", not _bool(value)
                except TypeError as exc:
                    raise ConfigError(f"bad value for no_cache in {source}: {exc}") from None
            if name not in known:
                raise ConfigError(
                    f"unknown setting {key!r} in {source}",
                    hint=f"known settings: {', '.join(sorted(known))}",
                )
            if value is None:
                continue
            try:
                values[name] = _coerce(name, value)
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"setting {key!r} in {source}: {exc}") from None
        try:
            return cls(**values)
        except ConfigError as exc:
            if source == "flags":
                raise
            raise ConfigError(f"{source}: {exc.message}", hint=exc.hint) from None

    @classmethod
    def from_toml(cls, path: str | Path, **overrides: Any) -> RunConfig:
        """Read a TOML config; ``overrides`` (flags; ``None`` = not given) win over the file.

        Keys are the field names (``batch_size`` or ``batch-size``), at the top level or in a
        ``[run]`` table.

        Raises:
            ConfigError: the file is missing or not TOML, or holds an unknown key or bad value.
        """
        file = Path(path).expanduser()
        doc = read_toml(file, what="config file")
        table = doc.get("run", doc) if set(doc) <= {"run"} else doc
        if not isinstance(table, dict):
            raise ConfigError(f"config file {file}: [run] must be a table")
        base = _relative_paths(dict(table), file.parent)
        merged = {**base, **{k: v for k, v in overrides.items() if v is not None}}
        if isinstance(base.get("llm"), Mapping) and isinstance(overrides.get("llm"), Mapping):
            merged["llm"] = {**base["llm"], **overrides["llm"]}  # flags win key by key
        # unknown flag names are programming errors of the caller; unknown file keys are user
        # errors: check the file's keys first so the message names the file
        cls.from_mapping(base, source=str(file))
        return cls.from_mapping(merged, source=f"{file} and flags")

    # -- identity -----------------------------------------------------------------------------

    def identity(self) -> dict[str, Any]:
        """The settings that change results (JSON-ready): used for the run hash and resume."""
        out = {}
        for key, value in asdict(self).items():
            if key in _NON_IDENTITY or (key in _NEW_IF_SET and value is None):
                continue
            if key == "id_mode" and value == "class":
                continue  # added later: the default keeps every earlier run's hash
            if key == "coupling" and value == "text":
                continue  # the default: text-coupled run hashes stay what they were
            if key == "dtype" and value == "float32":
                continue  # added later: float32 run hashes stay what they were
            if key == "llm":
                out[key] = self.llm.identity() if self.llm is not None else None
                continue
            out[key] = _jsonable(value)
        return out

    def config_hash(self) -> str:
        """Stable 12-hex digest of :meth:`identity`."""
        blob = json.dumps(self.identity(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:12]

    def to_json(self) -> dict[str, Any]:
        """All settings, JSON-ready (for the manifest)."""
        out = {k: _jsonable(v) for k, v in asdict(self).items()}
        out["llm"] = self.llm.to_json() if self.llm is not None else None
        return out

    def auto_name(self) -> str:
        """Deterministic directory name: ``<benchmark>-<sum>-<apm>-<mode>-<hash>``."""
        parts = [self.benchmark, _slug(self.sum), _slug(self.apm), self.mode,
                 self.config_hash()[:8]]
        return "-".join(p for p in parts if p)

    def run_dir(self) -> Path:
        """Where this run writes: ``output`` or ``runs/<auto_name()>``."""
        return self.output if self.output is not None else Path("runs") / self.auto_name()


# -- helpers ----------------------------------------------------------------------------------


def _check_choice(key: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{key} must be one of {', '.join(choices)}, got {value!r}")


def _split_list(value: Any) -> list[Any]:
    if isinstance(value, str):
        return [v.strip() for v in value.split(",") if v.strip()]
    if isinstance(value, (list, tuple)):
        return list(value)
    if isinstance(value, int) and not isinstance(value, bool):
        return [value]
    raise TypeError(f"expected a list or a comma-separated string, got {value!r}")


def _env_id(value: Any) -> str:
    text = str(value).strip()
    if re.fullmatch(r"[0-9]+", text):  # ASCII digits only: int() also reads "١" and "１"
        return f"env{int(text)}"
    return text


def _int(value: Any, what: str) -> int:
    if isinstance(value, bool):
        raise TypeError(f"expected {what}, got {value!r}")
    if isinstance(value, int):
        return value
    if isinstance(value, str) and re.fullmatch(r"\s*-?[0-9]+\s*", value):  # ASCII digits only
        return int(value)
    raise TypeError(f"expected {what}, got {value!r}")


def _bool(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.lower() in {"true", "false", "1", "0", "yes", "no"}:
        return value.lower() in {"true", "1", "yes"}
    raise TypeError(f"expected true or false, got {value!r}")


def _metrics(value: Any) -> tuple[str, ...]:
    out: list[str] = []
    for item in _split_list(value):
        name = str(item)
        expanded = _METRIC_ALIASES.get(name.lower())
        if expanded:
            out.extend(m for m in expanded if m not in out)
            continue
        match = next((m for m in DEFAULT_METRICS if m.lower() == name.lower()), name)
        if match not in out:
            out.append(match)
    return tuple(out)


_INT_FIELDS = {"batch_size", "num_beams", "max_steps", "max_output_chars"}
_BOOL_FIELDS = {"cache", "allow_pickle", "trust_remote_code", "save_observations", "progress"}
_PATH_FIELDS = {"data", "benchmarks", "output", "observations"}


def _nonfinite(value: Any) -> bool:
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, (list, tuple)):
        return any(_nonfinite(v) for v in value)
    return False


def _coerce(name: str, value: Any) -> Any:
    if _nonfinite(value):  # TOML's nan / inf, alone or in a list
        raise ValueError(f"NaN and infinity are not allowed, got {value!r}")
    if name in _PATH_FIELDS:
        if not isinstance(value, (str, Path)):
            raise TypeError(f"expected a path, got {value!r}")
        return Path(value).expanduser()
    if name in _INT_FIELDS:
        return _int(value, "a positive integer")
    if name in ("limit", "threads"):
        return _int(value, "a positive integer")
    if name in _BOOL_FIELDS:
        return _bool(value)
    if name == "seeds":
        return tuple(_int(v, "integer seeds") for v in _split_list(value))
    if name == "envs":
        items = _split_list(value)
        if [str(v).strip().lower() for v in items] == ["all"]:
            return None
        return tuple(dict.fromkeys(_env_id(v) for v in items))
    if name == "metrics":
        return _metrics(value)
    if name == "llm":
        if isinstance(value, LLMSettings):
            return value
        if not isinstance(value, Mapping):
            raise TypeError(f"expected a table of LLM settings, got {value!r}")
        return LLMSettings.from_mapping(value, source="[llm]")
    if not isinstance(value, str):
        raise TypeError(f"expected a string, got {value!r}")
    return value.strip()


def _relative_paths(table: dict[str, Any], base: Path) -> dict[str, Any]:
    """Input paths in a TOML file are relative to the file's folder (configs travel with data);
    ``output`` stays relative to the working directory, like the flag."""
    for key in list(table):
        if key.replace("-", "_") in {"data", "benchmarks", "observations"} \
                and isinstance(table[key], str):
            path = Path(table[key]).expanduser()
            table[key] = path if path.is_absolute() else base / path
    return table


def _jsonable(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple):
        return [_jsonable(v) for v in value]
    return value


_TRIAL_DIR = re.compile(r"seed-\d+")


def _slug(spec: str) -> str:
    """A readable name part for a model spec: ``bart=ckpt/apm-il/seed-0`` -> ``bart_apm_il_seed_0``.

    A trial folder (``seed-N``) keeps its parent's name, so the trials of two configurations
    (imitation and REINFORCE) do not share a name; a long slug keeps its two ends.
    """
    name, _, path = spec.partition("=")
    leaf = Path(path)
    if _TRIAL_DIR.fullmatch(leaf.name) and leaf.parent.name:
        text = f"{name}_{leaf.parent.name}_{leaf.name}"
    else:
        text = name if not path else f"{name}_{leaf.name}"
    slug = re.sub(r"[^A-Za-z0-9_.]+", "_", text).strip("_")
    return slug if len(slug) <= 40 else f"{slug[:19]}_{slug[-20:]}"

"""Named, versioned prompt templates for LLM planners, and the few-shot example picker.

A template is Jinja2 text (rendered in a sandbox with ``StrictUndefined``: a misspelt variable
is an error, never an empty string) for the system message and the user message, one user
text per mode (``program``: the whole program; ``next_step``: one line or ``[END]``). The
whole template and its digest go into the manifest and every cache key (``describe()``), so
a changed word is a different run. What the reply must look like is the template's
``reply_format`` (:mod:`vheval.models.llm.replies`). See docs/design/models.md, "LLM planners".

Variables a template may use (each maps to the pipeline input it reads, so the output cache
keys exactly what the prompt shows; :func:`template_inputs`):

- ``task_title``, ``description`` (task), ``summary`` (the SUM's text), ``history`` (list of
  executed program lines), ``env_id`` (env), ``objects`` (sorted class names in the current
  state graph: state), ``verbs`` (the VirtualHome action list, constant),
  ``examples`` (few-shot examples: training). Few-shot examples are also sent as earlier
  user/assistant turns, rendered with the same user text.
"""

from __future__ import annotations

import functools
import hashlib
import json
import random
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vheval.errors import ConfigError

if TYPE_CHECKING:
    from vheval.data.episode import Episode
    from vheval.models.types import ActionRequest

__all__ = [
    "TEMPLATES",
    "Example",
    "Message",
    "PromptTemplate",
    "get_template",
    "load_template_file",
    "pick_examples",
    "render_messages",
    "template_inputs",
]

Message = dict[str, str]
"""One chat message: ``{"role": "system"|"user"|"assistant", "content": ...}``."""

#: template variable -> the pipeline input (``APM_INPUTS``) it reads
_VARIABLE_INPUTS: Mapping[str, str | None] = {
    "task_title": "task", "description": "task", "summary": "summary", "history": "history",
    "env_id": "env", "objects": "state", "examples": "training", "verbs": None,
}
_REPLY_FORMATS = ("vh-lines", "vh-json", "eai-json")


@dataclass(frozen=True, slots=True)
class PromptTemplate:
    """A named, versioned prompt (recorded whole in the manifest)."""

    name: str
    """Registry name (``vh-program``) or the file's ``name``."""
    version: int
    """Bumped whenever the text changes (a new version is a new run and new cache keys)."""
    reply_format: str
    """What the reply must hold: ``vh-lines``, ``vh-json`` or ``eai-json``."""
    system: str
    """Jinja2 text of the system message ("" = none)."""
    user: str
    """Jinja2 text of the user message in ``program`` mode."""
    user_step: str
    """Jinja2 text of the user message in ``next_step`` mode (closed loop)."""
    shots: int = 0
    """Few-shot examples drawn from the training split (0 = zero-shot)."""
    source: str = "builtin"
    """``builtin`` or the template file's path."""

    def __post_init__(self) -> None:
        if self.reply_format not in _REPLY_FORMATS:
            raise ConfigError(f"prompt {self.name!r}: reply_format must be one of "
                              f"{', '.join(_REPLY_FORMATS)}, got {self.reply_format!r}")
        if isinstance(self.shots, bool) or not isinstance(self.shots, int) or self.shots < 0:
            raise ConfigError(f"prompt {self.name!r}: shots must be a non-negative integer, "
                              f"got {self.shots!r}")
        for text in (self.system, self.user, self.user_step):
            _compile(text, self.name)  # syntax errors and unknown variables, before any work

    def with_shots(self, shots: int | None) -> PromptTemplate:
        """This template with ``shots`` examples (None keeps its own)."""
        return self if shots is None else replace(self, shots=shots)

    def digest(self) -> str:
        """``sha256:`` of the template's text and settings (not of where it came from)."""
        body = {k: v for k, v in asdict(self).items() if k != "source"}
        blob = json.dumps(body, sort_keys=True, ensure_ascii=False).encode("utf-8")
        return "sha256:" + hashlib.sha256(blob).hexdigest()

    def to_json(self) -> dict[str, Any]:
        """The whole template plus its digest (manifest, cache keys)."""
        return {**asdict(self), "digest": self.digest()}


@dataclass(frozen=True, slots=True)
class Example:
    """One few-shot example from the training split."""

    task_title: str
    """The example's task title."""
    description: str
    """Its description."""
    summary: str
    """Its reference scene summary ("" when the benchmark has none)."""
    program: str
    """Its gold program, one ``[VERB] <object> (N)`` line per step (instance numbers)."""


def _env() -> Any:
    from jinja2 import StrictUndefined
    from jinja2.sandbox import SandboxedEnvironment

    return SandboxedEnvironment(undefined=StrictUndefined, autoescape=False,
                                keep_trailing_newline=False, trim_blocks=True,
                                lstrip_blocks=True)


@functools.lru_cache(maxsize=64)
def _compile(text: str, name: str) -> Any:
    """The compiled template (memoised: every request renders the same few texts)."""
    from jinja2 import TemplateSyntaxError, meta

    env = _env()
    try:
        unknown = sorted(meta.find_undeclared_variables(env.parse(text)) - set(_VARIABLE_INPUTS))
        if unknown:
            raise ConfigError(f"prompt {name!r} uses unknown variable(s) {', '.join(unknown)}",
                              hint=f"a template may use {', '.join(sorted(_VARIABLE_INPUTS))}")
        return env.from_string(text)
    except TemplateSyntaxError as exc:
        raise ConfigError(f"prompt {name!r}: template syntax error on line {exc.lineno}: "
                          f"{exc.message}") from None


def template_inputs(template: PromptTemplate) -> frozenset[str]:
    """The pipeline inputs (``APM_INPUTS``) the rendered prompt depends on: what its template
    texts mention, plus ``mode`` (it picks the text) and ``training`` when it has shots."""
    from jinja2 import meta

    env = _env()
    used: set[str] = set()
    for text in (template.system, template.user, template.user_step):
        used |= meta.find_undeclared_variables(env.parse(text))
    deps = {"mode"} | {dep for var in used if (dep := _VARIABLE_INPUTS.get(var)) is not None}
    if template.shots:
        deps |= {"training", "task", "summary"}  # examples are rendered with the user text
    return frozenset(deps)


def _verbs() -> list[str]:
    from vheval.program.verbs import ARITY

    return [f"[{v}]" + "".join(f" <object{i + 1}> (N)" if ARITY[v] > 1 else " <object> (N)"
                               for i in range(ARITY[v])) for v in sorted(ARITY)]


def _objects(graph: Mapping[str, Any] | None) -> list[str]:
    nodes = (graph or {}).get("nodes") or []
    return sorted({str(n.get("class_name")) for n in nodes
                   if isinstance(n, Mapping) and n.get("class_name")})


def render_messages(template: PromptTemplate, request: ActionRequest,
                    examples: Sequence[Example] = ()) -> list[Message]:
    """The chat messages for ``request``: system, then each example as a user/assistant pair
    (program mode; rendered with the same user text), then the request's user message.

    Raises:
        ConfigError: the template reads a value that cannot be rendered (StrictUndefined).
    """
    from jinja2 import UndefinedError

    verbs = _verbs()
    base = {"verbs": verbs, "examples": [asdict(e) for e in examples]}

    def fill(text: str, values: Mapping[str, Any]) -> str:
        try:
            return str(_compile(text, template.name).render(**base, **values)).strip()
        except UndefinedError as exc:
            raise ConfigError(f"prompt {template.name!r} cannot be rendered: {exc}") from None

    messages: list[Message] = []
    system = fill(template.system, _values(request)) if template.system.strip() else ""
    if system:
        messages.append({"role": "system", "content": system})
    for ex in examples:
        shown = {"task_title": ex.task_title, "description": ex.description,
                 "summary": ex.summary, "history": [], "env_id": request.env_id,
                 "objects": _objects(request.graph)}
        messages.append({"role": "user", "content": fill(template.user, shown)})
        messages.append({"role": "assistant", "content": ex.program})
    text = template.user if request.mode == "program" else template.user_step
    messages.append({"role": "user", "content": fill(text, _values(request))})
    return messages


def _values(request: ActionRequest) -> dict[str, Any]:
    return {"task_title": request.task_title, "description": request.description,
            "summary": request.summary, "history": list(request.history),
            "env_id": request.env_id, "objects": _objects(request.graph)}


def pick_examples(train: Sequence[Episode], k: int, seed: int) -> list[Example]:
    """``k`` examples from the training split, fixed by ``seed`` (independent of the order the
    episodes arrive in: they are sorted by id first).

    Raises:
        ConfigError: fewer than ``k`` training episodes.
    """
    if k == 0:
        return []
    pool = sorted(train, key=lambda ep: ep.id)
    if len(pool) < k:
        raise ConfigError(f"--shots {k} needs {k} training episodes; the training split has "
                          f"{len(pool)}", hint=f"use --shots {len(pool)} or fewer")
    chosen = random.Random(seed).sample(pool, k)
    return [Example(ep.task_title, ep.description, _reference_summary(ep),
                    _instance_program(ep.program_text)) for ep in chosen]


def _reference_summary(ep: Episode) -> str:
    meta = ep.meta or {}
    for key in ("summary", "reference_summary"):
        if isinstance(meta.get(key), str):
            return str(meta[key])
    many = meta.get("reference_summaries")
    if isinstance(many, list) and many and isinstance(many[0], str):
        return many[0]
    return ""


def _instance_program(text: str) -> str:
    """Gold steps with instance numbers only (``(1.47)`` -> ``(1)``): what the default
    ``--id-mode class`` reads a predicted ``(N)`` as."""
    from vheval.program import parse_program

    lines = []
    for step in parse_program(text).steps:
        parts = [f"[{step.action}]"]
        for ref in step.args:
            sid = ref.script_id if ref.script_id is not None else 1
            parts.append(f"<{ref.name}> ({sid})")
        lines.append(" ".join(parts))
    return "\n".join(lines)


_SYSTEM = """\
You are the action planner of a household robot in the VirtualHome simulator. You turn a task \
and a description of what the robot sees into a VirtualHome program.
A program is one step per line: an action in brackets, then its objects, each as <name> (N), \
where N numbers the instances of that object (1 for the first). Object names are lower case \
with underscores, e.g. <kitchen_table>.
The actions are:
{% for v in verbs %}{{ v }}
{% endfor %}"""

_USER = """\
Task: {{ task_title }}
Description: {{ description }}
What the robot sees: {{ summary }}"""

_STEP_TAIL = """
Steps done so far:
{% for h in history %}{{ h }}
{% else %}(none)
{% endfor %}"""

_VH_LINES = PromptTemplate(
    name="vh-program", version=1, reply_format="vh-lines",
    system=_SYSTEM + "Answer with the program only: one step per line, nothing else.",
    user=_USER + "\nWrite the program.",
    user_step=_USER + _STEP_TAIL + "Write the next step only, or [END] when the task is done.",
)

_VH_JSON = PromptTemplate(
    name="vh-json", version=1, reply_format="vh-json",
    system=_SYSTEM + 'Answer with JSON only: {"steps": ["[WALK] <kitchen> (1)", ...]}.',
    user=_USER + "\nWrite the program as JSON.",
    user_step=_USER + _STEP_TAIL
    + 'Write the next step as JSON, {"steps": ["<one step>"]}, or {"steps": []} when done.',
)

TEMPLATES: dict[str, PromptTemplate] = {
    "vh-program": _VH_LINES,
    "vh-fewshot": replace(_VH_LINES, name="vh-fewshot", shots=3),
    "vh-json": _VH_JSON,
}
"""The built-in templates: the paper's setting (SUM summary + task text) zero-shot, its
few-shot variant (3 training examples unless ``--shots``), and a JSON variant whose reply
can be constrained by a JSON schema (``--guided json-schema``). EAI's action-sequencing
prompt is ``eai-action-sequencing`` (:func:`get_template`)."""


def get_template(spec: str) -> PromptTemplate:
    """A built-in template by name, or a template file (``.toml``) by path.

    Raises:
        ConfigError: unknown name, or a file that is missing or malformed.
    """
    if spec in TEMPLATES:
        return TEMPLATES[spec]
    if spec == "eai-action-sequencing":
        from .eai_prompt import eai_template

        return eai_template()
    path = Path(spec).expanduser()
    if path.suffix == ".toml" or path.exists():
        return load_template_file(path)
    raise ConfigError(f"unknown prompt {spec!r}",
                      hint=f"use one of {', '.join([*TEMPLATES, 'eai-action-sequencing'])} "
                           "or a template file (.toml)")


def load_template_file(path: Path) -> PromptTemplate:
    """A user template: TOML with ``name``, ``version``, ``reply_format``, ``user``
    (and optionally ``system``, ``user_step``, ``shots``).

    Raises:
        ConfigError: missing file, bad TOML, an unknown or missing key, a bad template.
    """
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"prompt file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"prompt file {path} cannot be read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"prompt file {path} is not valid TOML: {exc}") from None
    known = {"name", "version", "reply_format", "system", "user", "user_step", "shots"}
    unknown = sorted(set(doc) - known)
    missing = sorted({"name", "version", "reply_format", "user"} - set(doc))
    if unknown or missing:
        raise ConfigError(f"prompt file {path}: " + "; ".join(
            ([f"unknown key(s) {', '.join(unknown)}"] if unknown else [])
            + ([f"missing key(s) {', '.join(missing)}"] if missing else [])),
            hint=f"keys: {', '.join(sorted(known))}")
    texts = {k: doc.get(k, "") for k in ("name", "reply_format", "system", "user", "user_step")}
    bad = [k for k, v in texts.items() if not isinstance(v, str)]
    version = doc["version"]
    if bad or isinstance(version, bool) or not isinstance(version, int):
        raise ConfigError(f"prompt file {path}: {', '.join(bad) or 'version'} has the wrong "
                          "type", hint="version is an integer, the other keys are strings")
    try:
        return PromptTemplate(
            name=texts["name"], version=version, reply_format=texts["reply_format"],
            system=texts["system"], user=texts["user"],
            user_step=texts["user_step"] or texts["user"], shots=doc.get("shots", 0),
            source=str(path))
    except ConfigError as exc:
        raise ConfigError(f"prompt file {path}: {exc.message}", hint=exc.hint) from None

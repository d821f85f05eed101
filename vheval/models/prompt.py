"""The APM input text: one documented template shared by inference, training and retrieval.

Template (fields separated by `` | ``, empty fields kept so positions stay stable)::

    task: <title>. <description> | scene: <summary> | done: <step1> ; <step2> | next: <program|step>

``done`` lists the history (closed loop) in canonical program text, ``none`` when empty; ``next``
says whether a whole program or one step is wanted. See docs/design/models.md.
"""

from __future__ import annotations

import re

from .types import ActionRequest

__all__ = ["TEMPLATE_VERSION", "apm_input"]

#: bump when the template changes (it is part of every APM cache key via ``describe()``)
TEMPLATE_VERSION = 1

_SPACE = re.compile(r"\s+")


def _clean(text: str) -> str:
    return _SPACE.sub(" ", text).strip()


def apm_input(request: ActionRequest) -> str:
    """The text an APM reads for ``request`` (pure; whitespace normalised).

    Example:
        >>> from vheval.models.types import ActionRequest
        >>> apm_input(ActionRequest("e", "env1", "Wash cup", "Clean it.", "I am in the kitchen."))
        'task: Wash cup. Clean it. | scene: I am in the kitchen. | done: none | next: program'
    """
    title = _clean(request.task_title).rstrip(".")
    task = f"{title}. {_clean(request.description)}".strip()
    done = " ; ".join(_clean(h) for h in request.history) or "none"
    want = "program" if request.mode == "program" else "step"
    return f"task: {task} | scene: {_clean(request.summary)} | done: {done} | next: {want}"

"""Untrusted text on a terminal: never Rich markup, never an escape sequence.

Paths, run and environment names, ``scores.json`` content, program text and model output reach
the terminal through Rich. Two things go wrong with raw strings there: Rich *markup* in them is
interpreted (``x[/]`` raises MarkupError, ``y[red]z`` loses text, ``[link=...]`` becomes a
hyperlink), and ESC/OSC sequences in them drive the terminal (retitle it, recolour, hide text).

One helper covers both, for every console vheval prints to (:func:`make_console`):

- a :class:`SafeConsole` never parses markup in the strings it prints (tables, titles, captions
  included); vheval's own styling is built as :class:`rich.text.Text` (:func:`styled`);
- every character it writes, outside Rich's own control codes, passes
  :func:`vheval.visible.visible`: control characters become control pictures (ESC -> "␛"),
  C1 controls and bidi overrides ``⟨U+0085⟩`` / ``⟨RLO⟩``, as the HTML report shows them.

:func:`safe` is the same treatment for a string that must be interpolated into markup (a
``Text.from_markup`` template, a progress column).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.segment import Segment
from rich.text import Text

from vheval.visible import visible

__all__ = ["SafeConsole", "make_console", "safe", "styled"]


def safe(text: object) -> str:
    """``text`` as markup that shows exactly its characters: controls made visible, ``[``
    escaped.

    Example:
        >>> safe("a[/]b\\x1b]0;pwned\\x07")
        'a\\\\[/]b␛]0;pwned␇'
    """
    return escape(visible(text))


def styled(*parts: str | tuple[str, str]) -> Text:
    """A line of plain and styled pieces, no markup parsed, controls made visible:
    ``styled(("error:", "bold red"), " ", message)``."""
    return Text.assemble(*(visible(p) if isinstance(p, str) else (visible(p[0]), p[1])
                           for p in parts))


class SafeConsole(Console):
    """A Rich console for untrusted text: markup off by default, every printed character made
    visible (see the module doc). Rich's own control segments (cursor moves of a live
    progress bar) pass unchanged."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("markup", False)
        super().__init__(*args, **kwargs)

    def render_str(self, text: str, **kwargs: Any) -> Text:
        # before Rich builds a Text, which would silently drop BEL, BS, VT, FF and CR
        return super().render_str(visible(text), **kwargs)

    def _render_buffer(self, buffer: Iterable[Segment]) -> str:
        return super()._render_buffer(
            seg if seg.control else Segment(visible(seg.text), seg.style, seg.control)
            for seg in buffer)


def make_console(*, stderr: bool = False, **kwargs: Any) -> SafeConsole:
    """The console every vheval command and progress display prints with."""
    return SafeConsole(stderr=stderr, **kwargs)

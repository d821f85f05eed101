"""Untrusted text made visible: control characters, bidi controls and lone surrogates.

Model outputs (and names in run files) may hold NUL, ESC, VT, FF, C1 controls, bidi overrides
(U+202E turns "evil" into "live" on screen) or lone surrogates (which cannot even be written
as UTF-8). Every report format shows them as visible marks instead of passing them through:

- C0 controls (except tab and newline) and DEL become their Unicode *control pictures*
  (U+2400 block: NUL -> "␀", ESC -> "␛", VT -> "␋", FF -> "␌", CR -> "␍", DEL -> "␡");
- C1 controls (U+0080-U+009F) and lone surrogates become ``⟨U+0085⟩``;
- bidi embeddings, overrides, isolates and marks (U+202A-U+202E, U+2066-U+2069, U+200E,
  U+200F, U+061C) become ``⟨RLO⟩``-style names, so they no longer reorder anything.

HTML additionally wraps each such mark in ``<span class="ctl">`` (so a literal "␛" in the text
stays distinguishable from an ESC) and isolates every untrusted text in ``<bdi>``; LaTeX gets an
ASCII form (``[U+001B]``) that pdflatex can typeset; the terminal gets :func:`visible` on every
character it prints (:mod:`vheval.terminal`).
"""

from __future__ import annotations

import re
import unicodedata

from markupsafe import Markup, escape

__all__ = ["BIDI_NAMES", "CONTROLS", "html_text", "visible", "visible_char"]

BIDI_NAMES: dict[int, str] = {
    0x061C: "ALM", 0x200E: "LRM", 0x200F: "RLM", 0x202A: "LRE", 0x202B: "RLE", 0x202C: "PDF",
    0x202D: "LRO", 0x202E: "RLO", 0x2066: "LRI", 0x2067: "RLI", 0x2068: "FSI", 0x2069: "PDI",
}
"""Bidi formatting characters and the short names shown in their place."""

#: every character that is replaced (tab and newline are kept: they are layout, not hostile)
CONTROLS = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e"
                      "\u2066-\u2069\ud800-\udfff]")


def visible_char(ch: str, *, ascii_only: bool = False) -> str:
    """The visible stand-in for one character matched by :data:`CONTROLS`.

    Example:
        >>> visible_char("\\x1b"), visible_char("\\u202e"), visible_char("\\x85")
        ('␛', '⟨RLO⟩', '⟨U+0085⟩')
        >>> visible_char("\\x1b", ascii_only=True)
        '[U+001B]'
    """
    cp = ord(ch)
    if ascii_only:
        return f"[{BIDI_NAMES[cp]}]" if cp in BIDI_NAMES else f"[U+{cp:04X}]"
    if cp < 0x20:
        return chr(0x2400 + cp)
    if cp == 0x7F:
        return "\u2421"
    if cp in BIDI_NAMES:
        return f"⟨{BIDI_NAMES[cp]}⟩"
    return f"⟨U+{cp:04X}⟩"


def visible(text: object, *, ascii_only: bool = False) -> str:
    """``text`` with every control, bidi control and lone surrogate replaced by a visible mark.

    Example:
        >>> visible("ok\\x00\\u202eevil")
        'ok␀⟨RLO⟩evil'
    """
    return CONTROLS.sub(lambda m: visible_char(m.group(0), ascii_only=ascii_only), str(text))


def _describe(ch: str) -> str:
    cp = ord(ch)
    if cp in BIDI_NAMES:
        name = BIDI_NAMES[cp]
    elif cp < 0x20 or cp == 0x7F:
        name = unicodedata.name(visible_char(ch)).replace("SYMBOL FOR ", "")
    elif cp <= 0x9F:
        name = "C1 CONTROL"
    else:
        name = "LONE SURROGATE"
    return f"U+{cp:04X} {name}"


def _html_marks(text: str) -> Markup:
    parts: list[str] = []
    last = 0
    for m in CONTROLS.finditer(text):
        parts.append(str(escape(text[last:m.start()])))
        ch = m.group(0)
        parts.append(f'<span class="ctl" title="{escape(_describe(ch))}">'
                     f"{escape(visible_char(ch))}</span>")
        last = m.end()
    parts.append(str(escape(text[last:])))
    return Markup("".join(parts))


def html_text(text: object, *, collapse_over: int | None = None, preview: int = 240) -> Markup:
    """Escaped, isolated (``<bdi>``) HTML for one untrusted text, controls shown visibly.

    Args:
        text: the untrusted value (``None`` renders as nothing).
        collapse_over: texts longer than this many characters (or of more than 40 lines)
            collapse into a ``<details>`` that shows the first ``preview`` characters and the
            length, and expands to the whole text.
        preview: characters shown while collapsed.

    Example:
        >>> str(html_text("a<b\\u202e"))
        '<bdi>a&lt;b<span class="ctl" title="U+202E RLO">⟨RLO⟩</span></bdi>'
    """
    raw = "" if text is None else str(text)
    body = Markup("<bdi>{}</bdi>").format(_html_marks(raw))
    if collapse_over is None or (len(raw) <= collapse_over and raw.count("\n") < 40):
        return body
    head = raw[:preview]
    return Markup('<details class="long"><summary><bdi>{}</bdi>… <span class="muted">'
                  "({} characters, show all)</span></summary>{}</details>").format(
        _html_marks(head), f"{len(raw):,}", body)

"""Compatibility home of :mod:`vheval.visible` (moved below ``vheval.report`` so that terminal
output can use it without importing the report package)."""

from vheval.visible import BIDI_NAMES, CONTROLS, html_text, visible, visible_char

__all__ = ["BIDI_NAMES", "CONTROLS", "html_text", "visible", "visible_char"]

"""EAI's action-sequencing prompt and JSON reply format, from :mod:`vheval.eai` (the EAI
benchmark's own prompt builder and output parser; this module only adapts their shapes).

Until :mod:`vheval.eai` is part of this installation both are refused with a clear error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vheval.errors import ConfigError

if TYPE_CHECKING:
    from .prompts import PromptTemplate
    from .replies import ParsedReply

__all__ = ["eai_template", "parse_eai_reply"]


def _missing() -> ConfigError:
    return ConfigError("the EAI action-sequencing prompt and reply format need vheval.eai "
                       "(EAI's prompt builder and output parser), which this version lacks",
                       hint="use --prompt vh-program, vh-fewshot or vh-json")


def eai_template() -> PromptTemplate:
    """EAI's action-sequencing prompt as a :class:`PromptTemplate`."""
    raise _missing()


def parse_eai_reply(text: str, mode: str) -> ParsedReply:
    """EAI's JSON action format -> program lines."""
    raise _missing()


def eai_schema() -> dict[str, object]:
    """The JSON schema of EAI's reply (``--guided json-schema``)."""
    raise _missing()

"""Documented caps on input sizes, so that one huge input is refused instead of exhausting
memory or time.

Each cap has a default and an environment variable that raises or lowers it. An input over a cap
is an input error (exit 2), and the message gives the cap and the variable. Measured before the
caps (issue 22, item 13): `vheval score` with a 1.3 MB hypothesis and a 1.3 MB reference reached
23 GB, because ROUGE-L's LCS table grows as the product of the two lengths. `vheval execute` with
one 55 MB line of 2.5 M steps used 3.7 GB. The defaults sit far above any real input. Run outputs
are already cut at `max_output_chars` (16 384) and VirtualHome programs have tens of steps.

| cap | default | variable | where |
| --- | --- | --- | --- |
| characters per hypothesis or reference | 20 000 | `VHEVAL_MAX_TEXT_CHARS` | `score`, run's text metrics |
| lines (steps) per program | 10 000 | `VHEVAL_MAX_PROGRAM_STEPS` | `execute` (that line), `check` |
| bytes per input line | 4 MiB | `VHEVAL_MAX_LINE_BYTES` | `execute` (that line) |
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from vheval.errors import ConfigError

__all__ = ["LINE_BYTES", "PROGRAM_STEPS", "TEXT_CHARS", "Cap"]


@dataclass(frozen=True, slots=True)
class Cap:
    """One size cap: its default and the environment variable that overrides it."""

    what: str
    """What is counted, for messages ("characters per hypothesis or reference")."""
    default: int
    env: str

    @property
    def value(self) -> int:
        """The cap in force (read on every use, so a test or a shell can change it).

        Raises:
            ConfigError: the variable is set to something other than a positive integer.
        """
        raw = os.environ.get(self.env)
        if raw is None or raw.strip() == "":
            return self.default
        text = raw.strip()
        if not (text.isascii() and text.isdigit()) or int(text) < 1:
            raise ConfigError(f"{self.env}={raw!r}: expected a positive integer ({self.what})",
                              hint=f"unset it for the default {self.default}")
        return int(text)

    def exceeded(self, size: int, subject: str) -> str | None:
        """The refusal message when ``size`` is over the cap, else None."""
        cap = self.value
        if size <= cap:
            return None
        return (f"{subject} has {size} {self.what.split(' per ')[0]}, over the cap of {cap} "
                f"{self.what}; raise it with {self.env}=N if this input is meant to be this "
                "large")


TEXT_CHARS = Cap("characters per hypothesis or reference", 20_000, "VHEVAL_MAX_TEXT_CHARS")
PROGRAM_STEPS = Cap("lines (steps) per program", 10_000, "VHEVAL_MAX_PROGRAM_STEPS")
LINE_BYTES = Cap("bytes per input line", 4 * 1024 * 1024, "VHEVAL_MAX_LINE_BYTES")

"""The error hierarchy. Library code raises these; only the CLI turns them into messages.

Every message states what was expected, what arrived and, where one exists, the fix.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "AdapterError",
    "ConfigError",
    "DataError",
    "GraphError",
    "JavaError",
    "MetricInputError",
    "ProgramParseError",
    "RegressionDetected",
    "VhevalError",
]


class VhevalError(Exception):
    """Root of every error vheval raises on purpose.

    Args:
        message: what went wrong (expected vs got).
        hint: how to fix it, shown on its own line by the CLI.
    """

    exit_code: int = 1

    def __init__(self, message: str, *, hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.hint = hint

    def __str__(self) -> str:
        return self.message if not self.hint else f"{self.message}\nFix: {self.hint}"


class ConfigError(VhevalError):
    """A setting, flag or config file is invalid. Raised before any work starts."""

    exit_code = 2


class DataError(VhevalError):
    """A data file is missing, malformed or in an unexpected layout.

    Args:
        message: what is wrong.
        path: the file (or archive member) concerned.
        line: 1-based line number, when known.
        hint: the fix.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        hint: str | None = None,
    ) -> None:
        where = ""
        if path is not None:
            where = f"{path}"
            if line is not None:
                where += f":{line}"
            where += ": "
        super().__init__(where + message, hint=hint)
        self.path = None if path is None else str(path)
        self.line = line


class GraphError(DataError):
    """An environment graph is malformed (unknown relation, dangling edge, no character...)."""


class ProgramParseError(VhevalError):
    """A program could not be parsed in strict mode. Carries the 1-based line and column."""

    def __init__(self, message: str, *, line: int, column: int, hint: str | None = None) -> None:
        super().__init__(f"line {line}, column {column}: {message}", hint=hint)
        self.line = line
        self.column = column


class AdapterError(VhevalError):
    """A SUM/APM adapter or checkpoint cannot be built or loaded."""


class MetricInputError(VhevalError):
    """Inputs to a metric are inconsistent (ids missing on one side, wrong types...)."""


class JavaError(VhevalError):
    """A Java-backed scorer is unavailable, failed or timed out."""


class RegressionDetected(VhevalError):
    """``vheval compare`` found a significant regression (exit code 3 is reserved for CI gates)."""

    exit_code = 1

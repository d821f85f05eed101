"""The error hierarchy. Library code raises these; only the CLI turns them into messages.

Every message states what was expected, what arrived and, where one exists, the fix.

Exit codes (one scheme for every command, see the README):
0 ok; 1 the thing checked failed (``CheckFailed``: a significant regression in ``vheval compare``,
a non-executable program in ``vheval check``); 2 usage, configuration or input error (``ConfigError``,
``DataError``, ``AdapterError``, ``MetricInputError``, ...); 3 an unexpected runtime failure
(``JavaError``, a bare ``VhevalError``, or any exception that is not a ``VhevalError``).
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "EXIT_CHECK_FAILED",
    "EXIT_INPUT",
    "EXIT_OK",
    "EXIT_RUNTIME",
    "AdapterError",
    "CheckFailed",
    "ConfigError",
    "DataError",
    "DownloadError",
    "GraphError",
    "JavaError",
    "MetricInputError",
    "ProgramParseError",
    "RegressionDetected",
    "RunStopped",
    "VhevalError",
]


EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_INPUT = 2
EXIT_RUNTIME = 3


class VhevalError(Exception):
    """Root of every error vheval raises on purpose.

    Args:
        message: what went wrong (expected vs got).
        hint: how to fix it, shown on its own line by the CLI.
    """

    exit_code: int = EXIT_RUNTIME

    def __init__(self, message: str, *, hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.hint = hint

    def __str__(self) -> str:
        return self.message if not self.hint else f"{self.message}\nFix: {self.hint}"


class ConfigError(VhevalError):
    """A setting, flag or config file is invalid. Raised before any work starts."""

    exit_code = EXIT_INPUT


class DataError(VhevalError):
    """A data file is missing, malformed or in an unexpected layout.

    Args:
        message: what is wrong.
        path: the file (or archive member) concerned.
        line: 1-based line number, when known.
        hint: the fix.
    """

    exit_code = EXIT_INPUT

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

    exit_code = EXIT_INPUT

    def __init__(self, message: str, *, line: int, column: int, hint: str | None = None) -> None:
        super().__init__(f"line {line}, column {column}: {message}", hint=hint)
        self.line = line
        self.column = column


class AdapterError(VhevalError):
    """A SUM/APM adapter or checkpoint cannot be built or loaded (missing, misspelled, refused)."""

    exit_code = EXIT_INPUT


class MetricInputError(VhevalError):
    """Inputs to a metric are inconsistent (ids missing on one side, wrong types...)."""

    exit_code = EXIT_INPUT


class DownloadError(VhevalError):
    """A download failed (no network, a broken transfer): the environment, not the input."""

    exit_code = EXIT_RUNTIME


class JavaError(VhevalError):
    """A Java-backed scorer failed or timed out at run time."""

    exit_code = EXIT_RUNTIME


class CheckFailed(VhevalError):
    """The thing a command checks failed (a regression, a non-executable program): exit 1."""

    exit_code = EXIT_CHECK_FAILED


class RegressionDetected(CheckFailed):
    """``vheval compare`` found a significant regression."""


class RunStopped(VhevalError):
    """A run that must stop now, keeping what it has written (an LLM planner's budget is spent,
    or its endpoint stopped answering). Unlike other adapter errors it is not confined to the
    episode it happened in: :func:`vheval.pipeline.calls.guarded_batch` lets it through and the
    runner records the session as ``stopped``. Subclasses set the exit code."""


"""The adversarial suite's harness: run a command, then check what a user relies on.

For every invocation it checks the exit code against the scheme in ``vheval.errors`` (0 ok,
1 check failed, 2 input/config error, 3 runtime failure), that stderr is one paragraph starting
with ``error:`` and holds no traceback, that every input file is byte-for-byte unchanged, and
that a failed command left no output (and no temp file) behind.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app

REPO = Path(__file__).resolve().parents[2]
DEMO_RUNS = REPO / "reports" / "demo" / "runs"


@pytest.fixture(autouse=True)
def _isolated(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    """Own cache per test session (never the user's), no debug tracebacks, 100 columns."""
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path_factory.getbasetemp() / "adv-cache"))
    monkeypatch.delenv("VHEVAL_DEBUG", raising=False)
    monkeypatch.setenv("COLUMNS", "100")


def digest(path: Path) -> str | None:
    """Content hash of a file or a whole folder (names and bytes); None when absent."""
    if not path.exists() and not path.is_symlink():
        return None
    if path.is_dir():
        h = hashlib.sha256()
        for sub in sorted(path.rglob("*")):
            h.update(str(sub.relative_to(path)).encode("utf-8", "surrogateescape"))
            if sub.is_file():
                h.update(sub.read_bytes())
        return "dir:" + h.hexdigest()
    return hashlib.sha256(path.read_bytes()).hexdigest()


@dataclass(frozen=True)
class Outcome:
    code: int
    stdout: str
    stderr: str


def _temp_leftovers(folders: Iterable[Path]) -> list[Path]:
    out = []
    for folder in folders:
        if folder.is_dir():
            out += [p for p in folder.iterdir() if p.name.startswith(".") and
                    p.name.endswith(".tmp")]
    return out


def invoke(args: Sequence[Any], *, code: int, inputs: Sequence[Path] = (),
           outputs: Sequence[Path] = (), message: str | None = None) -> Outcome:
    """Run ``vheval ARGS`` in-process and check the user-facing contract (see module doc).

    Args:
        code: the expected exit code.
        inputs: files/folders the command reads; they must be unchanged afterwards.
        outputs: files/folders it would write; on failure they must be as before (absent or
            unchanged) with no temp files beside them.
        message: a fragment the error paragraph must contain (case-insensitive).
    """
    before_in = {p: digest(p) for p in inputs}
    before_out = {p: digest(p) for p in outputs}
    result = CliRunner().invoke(app, [str(a) for a in args])
    err = result.stderr
    where = f"vheval {' '.join(str(a) for a in args)}\nexit {result.exit_code}\n" \
            f"stdout: {result.stdout[-1500:]}\nstderr: {err[-1500:]}"
    leaked = result.exception if not isinstance(result.exception, SystemExit) else None
    assert leaked is None, f"exception escaped the CLI: {leaked!r}\n{where}"
    assert result.exit_code == code, where
    assert "Traceback" not in err and "Traceback" not in result.stdout, where
    if code == 2 or (code == 1 and err.strip()):  # (a failed check may report on stdout only)
        paragraph = err.strip()
        assert paragraph.startswith(("error:", "regression:")), where
        assert "internal error" not in paragraph, where
        assert "\n\n" not in paragraph and len(paragraph.splitlines()) <= 8, where
        if message is not None:
            assert message.lower() in " ".join(paragraph.split()).lower(), where
    for p, h in before_in.items():
        assert digest(p) == h, f"input {p} changed\n{where}"
    if code != 0:
        for p, h in before_out.items():
            assert digest(p) == h, f"output {p} was left behind or changed\n{where}"
        leftovers = _temp_leftovers({p.parent for p in outputs} | {p for p in outputs})
        assert not leftovers, f"temp files left: {leftovers}\n{where}"
    return Outcome(result.exit_code, result.stdout, err)


# --------------------------------------------------------------------------- bad inputs

#: one file per class of bad JSON input (None = the path does not exist; "DIR" = a folder)
BAD_JSON: dict[str, bytes | str | None] = {
    "missing": None,
    "directory": "DIR",
    "empty": b"",
    "whitespace": b"  \n\n",
    "non_utf8": b'{"a": "caf\xe9"}\n',
    "utf16": '{"a": ["x"]}'.encode("utf-16"),
    "malformed_json": b'{"a": [1, 2\n',
    "truncated": b'{"schema_version": 1, "rows": [{"env": "env1", "va',
    "lone_surrogate": b'{"a": ["\\ud800"], "schema_version": 1, "rows": ["\\udc00"]}',
    "wrong_type_list": b"[1, 2, 3]",
    "wrong_type_scalar": b"42",
    "nan": b'{"a": NaN, "schema_version": NaN}',
    "inf": b'{"a": Infinity, "schema_version": -Infinity}',
    "huge_number": b'{"a": 1e400, "schema_version": 100000000000000000000000000000}',
    "deep_nesting": b"[" * 100_000 + b"]" * 100_000,
    "nul_bytes": b'{"a": "x\x00y"}\x00',
}


def make_input(folder: Path, name: str, content: bytes | str | None) -> Path:
    """Create one input of a class under ``folder`` and return its path."""
    path = folder / name
    if content == "DIR":
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    elif isinstance(content, str):
        path.write_text(content, encoding="utf-8")
    return path


def copy_run(name: str, dest: Path) -> Path:
    """A copy of one committed demo run (scores, records, manifest) to mutate."""
    src = next(p for p in sorted(DEMO_RUNS.iterdir()) if name in p.name)
    out = dest / src.name
    shutil.copytree(src, out)
    return out


def read_only_folder(tmp_path: Path) -> Path:
    """A folder this process cannot write (root ignores mode bits: then /proc/sys)."""
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    if os.access(folder, os.W_OK):
        folder.chmod(0o755)
        alt = Path("/proc/sys")
        if alt.is_dir() and not os.access(alt, os.W_OK):
            return alt
        pytest.skip("no folder is read-only for this user")
    return folder

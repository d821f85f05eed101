"""Output files that are complete or absent: temp file in the same folder, then rename.

Every command that writes a user-named output goes through here, so that an interrupted or failed
command never leaves a half-written file looking complete, and an output path that is also an
input is refused before anything is opened for writing.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from vheval.errors import ConfigError

__all__ = ["atomic_output", "check_output_dir", "check_output_path", "write_bytes_atomic",
           "write_text_atomic"]


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_output_path(output: str | Path, *, inputs: Iterable[str | Path] = (),
                      option: str = "--output") -> Path:
    """Validate an output path before any work: its folder exists and is writable, it is no input.

    Raises:
        ConfigError: the output names an input file (also through a link), a directory, or a
            folder that does not exist or cannot be written.
    """
    out = Path(output).expanduser()
    for given in inputs:
        src = Path(given).expanduser()
        if out.resolve() == src.resolve() or _same_file(out, src):
            raise ConfigError(
                f"{option} {out} is also an input file; writing it would destroy the input",
                hint=f"choose another {option} path",
            )
    if out.is_dir():
        raise ConfigError(f"{option} {out} is a directory, not a file",
                          hint=f"name a file inside it, e.g. {out / 'out.jsonl'}")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"{option} {out}: folder {parent} does not exist",
                          hint=f"create it first (mkdir -p {parent}) or choose another path")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {out}: folder {parent} is not writable",
                          hint="choose a folder you can write to")
    return out


def check_output_dir(output: str | Path, *, inputs: Iterable[str | Path] = (),
                     option: str = "--out") -> Path:
    """Validate an output *folder* before any work (it may not exist yet: it is created).

    Raises:
        ConfigError: the folder is an input (a run directory, a file read), is an existing
            file, or it (or, when absent, its nearest existing parent) cannot be written.
    """
    out = Path(output).expanduser()
    for given in inputs:
        src = Path(given).expanduser()
        if out.resolve() == src.resolve() or _same_file(out, src):
            raise ConfigError(f"{option} {out} is also an input; writing there would mix outputs "
                              "into it", hint=f"choose another {option} folder")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{option} {out} is a file, not a folder",
                          hint=f"choose a folder (it is created if missing), not {out}")
    probe = out
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and (not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK)):
        what = "is a file" if not probe.is_dir() else "is not writable"
        raise ConfigError(f"{option} {out}: {probe} {what}",
                          hint="choose a folder you can write to")
    return out


@contextlib.contextmanager
def atomic_output(path: str | Path, mode: str = "w", *,
                  encoding: str | None = "utf-8") -> Iterator[IO[Any]]:
    """Open a temp file beside ``path``; rename it onto ``path`` only if the block succeeds.

    On any exception the temp file is removed and ``path`` is left as it was.

    Example:
        >>> import tempfile, pathlib
        >>> d = pathlib.Path(tempfile.mkdtemp())
        >>> with atomic_output(d / "x.txt") as fh:
        ...     _ = fh.write("done")
        >>> (d / "x.txt").read_text()
        'done'
    """
    target = Path(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent if str(target.parent) else ".",
                               prefix=f".{target.name}.", suffix=".tmp")
    binary = "b" in mode
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; an output gets the usual mode
        with os.fdopen(fd, mode, encoding=None if binary else encoding) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_output(path, "w") as fh:
        fh.write(text)


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_output(path, "wb", encoding=None) as fh:
        fh.write(data)

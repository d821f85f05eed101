"""Outputs that never destroy a file: checked before work, complete or absent, streams kept.

Every command that writes a user-named output goes through here, so that

- an output that is also an input (the same resolved path *or* the same inode: a hard link,
  a symlink, ``./x`` vs ``x``) is refused before anything is opened for writing;
- a regular file is written to a temp file beside it and renamed onto it, so an interrupted
  or failed command never leaves a half-written file looking complete (and a full disk leaves
  no temp file behind);
- a character device, a FIFO, a socket or ``-`` (stdout) is written *through*, never renamed
  onto (``--output /dev/null`` stays the system's /dev/null);
- a symbolic link to a regular file is refused (vheval never follows a link onto another file;
  name the target itself); a link to a device or FIFO is written through like its target;
- an output *folder* vheval did not write is refused unless ``--force``
  (:func:`claim_output_dir`, :data:`MARKER`);
- lock files are opened with ``O_NOFOLLOW`` and never truncated (:func:`open_lock`).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import stat
import sys
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from vheval.errors import ConfigError, VhevalError

__all__ = ["DISK_ERRNOS", "MARKER", "STDOUT", "OutputError", "append_text_atomic", "atomic_output", "check_output_dir",
           "check_output_path", "claim_output_dir", "disk_error", "file_identity", "is_stdout",
           "mark_output_dir", "marked_output_dir", "open_append", "open_lock", "refuse_inputs", "same_file",
           "write_bytes_atomic", "write_text_atomic"]

STDOUT = "-"
"""The output name that means standard output."""

MARKER = ".vheval-output"
"""File vheval writes into every output folder it creates (``report``, ``tables``, ``train``,
``data build``); a non-empty folder without it is a user's and is refused unless ``--force``."""

#: errno values that mean "the disk, not vheval": reported as one clean paragraph
DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO})


class OutputError(VhevalError):
    """An output could not be written for a reason of the machine (full disk, quota, read-only
    file system, I/O error): exit 3, one paragraph, the output left as it was."""


def disk_error(path: str | Path, exc: OSError) -> OutputError:
    """The :class:`OutputError` for ``exc`` raised while writing ``path``."""
    return OutputError(f"cannot write {path}: {exc.strerror or exc}",
                       hint="free some space (or choose an output on another disk) and rerun; "
                            "nothing half-written was left behind")


def is_stdout(path: str | Path | None) -> bool:
    """True for the output name ``-`` (standard output)."""
    return path is not None and str(path) == STDOUT


def file_identity(path: str | Path) -> tuple[int, int] | None:
    """(device, inode) of an existing path (links followed), or None."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether ``a`` and ``b`` name one file: equal resolved paths or equal (device, inode)."""
    pa, pb = Path(a).expanduser(), Path(b).expanduser()
    try:
        if pa.resolve() == pb.resolve():
            return True
    except (OSError, RuntimeError, ValueError):
        pass
    ia = file_identity(pa)
    return ia is not None and ia == file_identity(pb)


def _is_stream(path: Path) -> bool:
    """An existing character device, FIFO or socket (also through a link)."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)


def _inside(path: Path, folder: Path) -> bool:
    try:
        return path.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError, ValueError):
        return False


def refuse_inputs(output: str | Path, inputs: Iterable[str | Path | None], *,
                  option: str = "--output", writes: Iterable[str] | None = None) -> None:
    """Raise if ``output`` (a file, or a folder and the ``writes`` inside it) is an input.

    Args:
        output: the output file or folder.
        inputs: every path the command reads (None entries are skipped).
        writes: for a folder output, the names written inside it; an input that is one of
            them (or lies inside one) is refused. None: any input inside the folder is refused.

    Raises:
        ConfigError: naming the option, the output and the input it would destroy.
    """
    if is_stdout(output):
        return
    out = Path(output).expanduser()
    targets = [out] if writes is None else [out, *(out / w for w in writes)]
    for given in inputs:
        if given is None or is_stdout(given) or not str(given):
            continue
        src = Path(given).expanduser()
        hit = any(same_file(t, src) for t in targets)
        if not hit and out.is_dir():
            hit = _inside(src, out) if writes is None else any(
                _inside(src, t) for t in targets[1:] if t.is_dir())
        if hit:
            raise ConfigError(
                f"{option} {out} is also an input ({src}); writing it would destroy the input",
                hint=f"choose another {option} path")


def check_output_path(output: str | Path, *, inputs: Iterable[str | Path | None] = (),
                      option: str = "--output") -> Path:
    """Validate an output file before any work: no input, no folder, no link to a file, and a
    folder that exists and is writable (a device, FIFO or ``-`` is written through).

    Raises:
        ConfigError: the output names an input file (same path or inode), a directory, a
            symbolic link to a file or a dangling one, or a folder that does not exist or cannot
            be written.
    """
    if is_stdout(output):
        return Path(STDOUT)
    out = Path(output).expanduser()
    refuse_inputs(out, inputs, option=option, writes=())
    if out.is_dir():
        raise ConfigError(f"{option} {out} is a directory, not a file",
                          hint=f"name a file inside it, e.g. {out / 'out.jsonl'}")
    if _is_stream(out):
        return out
    if out.is_symlink():
        target = os.path.realpath(out)
        raise ConfigError(
            f"{option} {out} is a symbolic link (to {target}); vheval replaces outputs "
            "atomically and never follows a link onto another file",
            hint=f"name the target itself ({option} {target}) or remove the link")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"{option} {out}: folder {parent} does not exist",
                          hint=f"create it first (mkdir -p {parent}) or choose another path")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {out}: folder {parent} is not writable",
                          hint="choose a folder you can write to")
    return out


def check_output_dir(output: str | Path, *, inputs: Iterable[str | Path | None] = (),
                     option: str = "--out", writes: Iterable[str] | None = ()) -> Path:
    """Validate an output *folder* before any work (it may not exist yet: it is created).

    Args:
        writes: names written inside the folder; an input that is one of them is refused
            (None: any input inside the folder is refused; the default only the folder itself).

    Raises:
        ConfigError: the folder is an input (a run directory, a file read), is an existing
            file or a symbolic link, or it (or, when absent, its nearest existing parent)
            cannot be written.
    """
    out = Path(output).expanduser()
    try:
        refuse_inputs(out, inputs, option=option, writes=writes)
    except ConfigError as exc:
        raise ConfigError(exc.message.replace("would destroy the input",
                                              "would mix outputs into it or destroy it"),
                          hint=f"choose another {option} folder") from None
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{option} {out} is a file, not a folder",
                          hint=f"choose a folder (it is created if missing), not {out}")
    probe = out
    while not probe.exists():
        if probe.is_symlink():
            raise ConfigError(f"{option} {out}: {probe} is a dangling symbolic link",
                              hint="remove the link or choose another folder")
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and (not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK)):
        what = "is a file" if not probe.is_dir() else "is not writable"
        raise ConfigError(f"{option} {out}: {probe} {what}",
                          hint="choose a folder you can write to")
    return out


def _marker_kind(folder: Path) -> str | None:
    """The kind recorded in ``folder``'s marker, or None (no marker, a link, unreadable)."""
    marker = folder / MARKER
    try:
        if marker.is_symlink() or not marker.is_file() or marker.stat().st_size > 4096:
            return None
        doc = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if isinstance(doc, dict) and doc.get("written_by") == "vheval":
        kind = doc.get("kind")
        return kind if isinstance(kind, str) else ""
    return None


def claim_output_dir(output: str | Path, *, kind: str, force: bool = False,
                     inputs: Iterable[str | Path | None] = (), option: str = "--out",
                     writes: Iterable[str] | None = (), legacy: Iterable[str] = ()) -> Path:
    """:func:`check_output_dir`, then refuse an existing, non-empty folder vheval did not write.

    A folder is vheval's when it holds :data:`MARKER` of the same ``kind`` (or, for folders
    written before markers existed, a file matching one of the ``legacy`` glob patterns). Nothing is created here:
    :func:`mark_output_dir` writes the marker just before the first output.

    Raises:
        ConfigError: as :func:`check_output_dir`; or the folder holds files and no marker of
            ``kind`` (unless ``force``).
    """
    out = check_output_dir(output, inputs=inputs, option=option, writes=writes)
    if force or not out.is_dir():
        return out
    try:
        entries = sorted(p.name for p in out.iterdir())
    except OSError as exc:
        raise ConfigError(f"{option} {out} cannot be listed: {exc.strerror or exc}",
                          hint="choose a folder you can read and write") from None
    if not entries:
        return out
    found = _marker_kind(out)
    if found == kind or (found is None and any(next(out.glob(pat), None) is not None
                                               for pat in legacy)):
        return out
    shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
    what = (f"was written by another vheval command ({found or 'unknown'}, not {kind})"
            if found is not None else f"holds files vheval did not write ({shown})")
    raise ConfigError(f"{option} {out} {what}; vheval never replaces a folder's files it did not "
                      "write",
                      hint=f"choose a new or empty folder, or pass --force to write into {out} "
                           "anyway (files of the same names are replaced)")


def mark_output_dir(folder: str | Path, *, kind: str) -> None:
    """Create ``folder`` (and parents) and write :data:`MARKER` into it (once)."""
    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        if exc.errno in DISK_ERRNOS:
            raise disk_error(out, exc) from None
        raise ConfigError(f"cannot create the output folder {out}: {exc.strerror or exc}",
                          hint="choose a folder you can write to") from None
    if _marker_kind(out) == kind:
        return
    from vheval import __version__

    doc = {"written_by": "vheval", "kind": kind, "version": __version__,
           "note": "vheval writes this file into folders it creates; it refuses to write into a "
                   "folder that holds files without it unless --force"}
    marker = out / MARKER
    if marker.is_symlink():
        marker.unlink()
    write_text_atomic(marker, json.dumps(doc, indent=1) + "\n")


@contextlib.contextmanager
def marked_output_dir(folder: str | Path, *, kind: str) -> Iterator[Path]:
    """:func:`mark_output_dir` for the duration of a block that writes into ``folder``; when the
    block fails before writing anything else, the marker (and a folder this call created) is
    removed again, so a refused command leaves nothing behind."""
    out = Path(folder)
    created = not out.exists()
    had_marker = (out / MARKER).exists()
    mark_output_dir(out, kind=kind)
    try:
        yield out
    except BaseException:
        with contextlib.suppress(OSError):
            if not had_marker and [p.name for p in out.iterdir()] == [MARKER]:
                (out / MARKER).unlink()
                if created:
                    out.rmdir()
        raise


def open_lock(path: str | Path) -> int:
    """Open (creating) a lock file for ``fcntl.flock``: never through a link, never truncated,
    and only a regular file.

    Returns:
        the open file descriptor (the caller closes it).

    Raises:
        ConfigError: ``path`` is a symbolic link, or exists and is not a regular file.
    """
    lock = Path(path)
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC | os.O_NOCTTY
    try:
        fd = os.open(lock, flags, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ConfigError(f"the lock file {lock} is a symbolic link; vheval never opens a lock "
                              "through a link", hint=f"remove {lock} (vheval recreates it)") from None
        raise ConfigError(f"cannot open the lock file {lock}: {exc.strerror or exc}",
                          hint="remove it, or choose another output folder") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise ConfigError(f"the lock file {lock} is not a regular file",
                          hint=f"remove {lock} (vheval recreates it)")
    return fd


def open_append(path: str | Path) -> IO[bytes]:
    """Open an append-only log (``records.jsonl``) for binary appends: never through a link,
    and only a regular file.

    Raises:
        ConfigError: ``path`` is a symbolic link or not a regular file.
    """
    log = Path(path)
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    try:
        fd = os.open(log, flags, 0o666)
    except OSError as exc:
        if exc.errno in DISK_ERRNOS:
            raise disk_error(log, exc) from None
        why = "is a symbolic link" if exc.errno == errno.ELOOP else f"cannot be opened: {exc.strerror}"
        raise ConfigError(f"{log} {why}; vheval appends only to a regular file of its own",
                          hint="remove it, or choose another output folder") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise ConfigError(f"{log} is not a regular file",
                          hint="remove it, or choose another output folder")
    os.set_blocking(fd, True)
    return os.fdopen(fd, "ab")


class _Unclosed:
    """A stream handed to a ``with`` block that must not close it (stdout)."""

    def __init__(self, stream: IO[Any]) -> None:
        self._stream = stream

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)

    def close(self) -> None:
        self._stream.flush()


def _open_stream(target: Path, binary: bool, encoding: str | None) -> IO[Any]:
    """Open a device/FIFO for writing without truncating or renaming; a FIFO without a reader
    is refused instead of blocking forever."""
    try:
        fd = os.open(target, os.O_WRONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as exc:
        if exc.errno == errno.ENXIO:
            raise ConfigError(f"{target} is a FIFO that nobody reads",
                              hint="start its reader first, or choose a file") from None
        raise ConfigError(f"cannot open {target} for writing: {exc.strerror or exc}") from None
    os.set_blocking(fd, True)
    return os.fdopen(fd, "wb" if binary else "w", encoding=None if binary else encoding)


@contextlib.contextmanager
def atomic_output(path: str | Path, mode: str = "w", *,
                  encoding: str | None = "utf-8") -> Iterator[IO[Any]]:
    """Open a temp file beside ``path``; rename it onto ``path`` only if the block succeeds.

    On any exception the temp file is removed and ``path`` is left as it was. ``-`` writes to
    stdout, and a device or FIFO (also through a link) is written through, never replaced.

    Raises:
        ConfigError: ``path`` is a symbolic link to a regular file (see the module doc).
        OutputError: the disk is full (or read-only, or failing); ``path`` is left as it was.

    Example:
        >>> import tempfile, pathlib
        >>> d = pathlib.Path(tempfile.mkdtemp())
        >>> with atomic_output(d / "x.txt") as fh:
        ...     _ = fh.write("done")
        >>> (d / "x.txt").read_text()
        'done'
    """
    binary = "b" in mode
    if is_stdout(path):
        stream: IO[Any] = sys.stdout.buffer if binary else sys.stdout
        yield _Unclosed(stream)  # type: ignore[misc]
        stream.flush()
        return
    target = Path(path)
    if _is_stream(target):
        with _open_stream(target, binary, encoding) as fh:
            yield fh
        return
    if target.is_symlink():
        raise ConfigError(f"{target} is a symbolic link (to {os.path.realpath(target)}); vheval "
                          "replaces outputs atomically and never follows a link onto another file",
                          hint="name the target itself, or remove the link")
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent if str(target.parent) else ".",
                                   prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        if exc.errno in DISK_ERRNOS:
            raise disk_error(target, exc) from None
        raise
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; an output gets the usual mode
        with os.fdopen(fd, mode, encoding=None if binary else encoding) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.errno in DISK_ERRNOS:
            raise disk_error(target, exc) from None
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_output(path, "w") as fh:
        fh.write(text)


def append_text_atomic(path: str | Path, text: str, *, option: str = "--output") -> None:
    """Append ``text`` to a file by rewriting it whole, atomically (readers see the old or the
    new file, never half); a device, FIFO or ``-`` just receives ``text`` (nothing is read from
    it, so a link to a pipe never blocks).

    Raises:
        DataError: the existing file cannot be read (not UTF-8, unreadable).
    """
    from vheval.errors import DataError

    target = Path(path)
    old = ""
    if not is_stdout(path) and not _is_stream(target) and target.exists():
        try:
            old = target.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise DataError(f"{option} {target} exists but cannot be read to append to it: {exc}",
                            path=target) from None
    write_text_atomic(path, old + text)


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_output(path, "wb", encoding=None) as fh:
        fh.write(data)

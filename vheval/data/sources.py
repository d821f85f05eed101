"""Read a data folder, a ``.zip`` or a ``.tar.*`` archive in place, through one interface.

Why: the official program dataset is 375 MB unpacked but under 1 MB as ``.tar.xz``; vheval lists
and reads it without unpacking to disk. Compressed tars have no random access, so:

- :meth:`DataSource.iter_members` streams members in archive order (one decompression pass);
- :meth:`DataSource.names` on a compressed tar needs one pass the first time; the member list and
  each member's offset in the uncompressed stream are then cached as JSON in
  ``vheval.paths.cache_dir()/archive-index`` (keyed by path and content digest), so later listings
  are instant;
- :meth:`DataSource.read_bytes` on a compressed tar decompresses forward to the member's offset
  (seconds at worst for the shared archive; see docs/design/data.md for measured costs).

Every failure (missing file, truncated or corrupt archive, missing member) is a
:class:`~vheval.errors.DataError` naming the file and member.
"""

from __future__ import annotations

import hashlib
import json
import lzma
import os
import tarfile
import zipfile
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import IO, Protocol, cast, runtime_checkable

from vheval.digest import file_sha256
from vheval.errors import DataError
from vheval.paths import cache_dir

__all__ = [
    "TAR_SUFFIXES",
    "DataSource",
    "DirSource",
    "TarSource",
    "ZipSource",
    "is_archive",
    "open_source",
]

TAR_SUFFIXES = (".tar", ".tar.gz", ".tgz", ".tar.xz", ".txz", ".tar.bz2", ".tbz2")
_INDEX_VERSION = 1
_CORRUPT = (tarfile.TarError, EOFError, OSError, lzma.LZMAError, zlib.error, zipfile.BadZipFile)
Predicate = Callable[[str], bool]


@runtime_checkable
class DataSource(Protocol):
    """A read-only tree of files: a directory or an archive.

    Member names are POSIX paths relative to the root (``a/b/c.txt``), files only.
    """

    path: Path

    def names(self) -> list[str]:
        """Every file member, in archive (or sorted directory) order."""
        ...

    def read_bytes(self, member: str) -> bytes:
        """The bytes of one member; :class:`DataError` when it is missing or unreadable."""
        ...

    def iter_members(self, predicate: Predicate | None = None) -> Iterator[tuple[str, bytes]]:
        """Stream ``(name, bytes)`` for members where ``predicate(name)`` holds, in archive order."""
        ...

    def describe(self, member: str = "") -> str:
        """``archive.tar.xz!member`` style location for messages."""
        ...


def is_archive(path: Path) -> bool:
    """Whether ``path`` names a ``.zip`` or ``.tar.*`` file (by suffix)."""
    name = path.name.lower()
    return name.endswith(".zip") or name.endswith(TAR_SUFFIXES)


def open_source(path: str | Path) -> DataSource:
    """Open a directory, ``.zip`` or ``.tar[.gz|.xz|.bz2]`` for reading in place.

    Raises:
        DataError: the path is missing or is neither a directory nor a supported archive.
    """
    p = Path(path).expanduser()
    if not p.exists():
        raise DataError(
            "no such file or directory",
            path=p,
            hint="pass --data PATH pointing at a VirtualHome data root, or run `vheval data fetch`",
        )
    if p.is_dir():
        return DirSource(p)
    name = p.name.lower()
    if name.endswith(".zip"):
        return ZipSource(p)
    if name.endswith(TAR_SUFFIXES):
        return TarSource(p)
    raise DataError(
        f"expected a directory, a .zip or a .tar archive ({', '.join(TAR_SUFFIXES)}), got a file "
        f"with suffix {p.suffix!r}",
        path=p,
        hint="unpack it elsewhere or point --data at the folder that contains it",
    )


def _check_member(member: str) -> str:
    pure = PurePosixPath(member)
    if pure.is_absolute() or ".." in pure.parts:
        raise DataError(f"member name {member!r} escapes the data root")
    return str(pure)


@dataclass(slots=True)
class DirSource:
    """A plain directory."""

    path: Path

    def names(self) -> list[str]:
        out: list[str] = []
        for dirpath, dirnames, filenames in os.walk(self.path):
            dirnames.sort()
            rel = Path(dirpath).relative_to(self.path)
            for fn in sorted(filenames):
                out.append((rel / fn).as_posix())
        return out

    def read_bytes(self, member: str) -> bytes:
        target = self.path / _check_member(member)
        try:
            return target.read_bytes()
        except FileNotFoundError:
            raise DataError("file not found", path=target) from None
        except OSError as exc:
            raise DataError(f"cannot read: {exc.strerror or exc}", path=target) from None

    def iter_members(self, predicate: Predicate | None = None) -> Iterator[tuple[str, bytes]]:
        for name in self.names():
            if predicate is None or predicate(name):
                yield name, self.read_bytes(name)

    def describe(self, member: str = "") -> str:
        return str(self.path / member) if member else str(self.path)


@dataclass(slots=True)
class ZipSource:
    """A ``.zip`` archive (random access via its central directory)."""

    path: Path

    def _open(self) -> zipfile.ZipFile:
        try:
            return zipfile.ZipFile(self.path)
        except (zipfile.BadZipFile, OSError, EOFError) as exc:
            raise DataError(
                f"not a readable zip archive ({exc}); the file is truncated or corrupt",
                path=self.path,
                hint="download it again (`vheval data fetch`) or check its size and hash",
            ) from None

    def names(self) -> list[str]:
        with self._open() as zf:
            return [i.filename for i in zf.infolist() if not i.is_dir()]

    def read_bytes(self, member: str) -> bytes:
        with self._open() as zf:
            return self._read(zf, member)

    def _read(self, zf: zipfile.ZipFile, member: str) -> bytes:
        try:
            return zf.read(member)
        except KeyError:
            raise DataError("member not found in the archive", path=self.describe(member)) from None
        except _CORRUPT as exc:
            raise DataError(
                f"cannot decompress member ({exc}); the archive is truncated or corrupt",
                path=self.describe(member),
                hint="download it again (`vheval data fetch`)",
            ) from None

    def iter_members(self, predicate: Predicate | None = None) -> Iterator[tuple[str, bytes]]:
        with self._open() as zf:
            for info in zf.infolist():
                if info.is_dir() or (predicate is not None and not predicate(info.filename)):
                    continue
                yield info.filename, self._read(zf, info.filename)

    def describe(self, member: str = "") -> str:
        return f"{self.path}!{member}" if member else str(self.path)


@dataclass(frozen=True, slots=True)
class _Entry:
    name: str
    offset: int
    """Offset of the member's data in the uncompressed tar stream."""
    size: int


class TarSource:
    """A ``.tar`` (optionally gz/xz/bz2-compressed) archive, streamed, never unpacked to disk."""

    __slots__ = ("_index", "path")

    def __init__(self, path: Path) -> None:
        self.path = path
        self._index: dict[str, _Entry] | None = None

    def describe(self, member: str = "") -> str:
        return f"{self.path}!{member}" if member else str(self.path)

    def _corrupt(self, exc: BaseException, member: str = "") -> DataError:
        return DataError(
            f"cannot read the tar archive ({type(exc).__name__}: {exc}); it is truncated or "
            "corrupt",
            path=self.describe(member),
            hint="download it again (`vheval data fetch`) or compare its size and hash with the "
            "release",
        )

    @contextmanager
    def _stream(self) -> Iterator[tarfile.TarFile]:
        # Decompress with the codec's own buffered reader and let tarfile stream the plain tar:
        # tarfile's built-in ``r|xz`` re-slices one huge decompressed buffer per small read,
        # which is quadratic on this highly compressible archive (minutes instead of ~1 s).
        try:
            raw = _open_decompressed(self.path)
        except _CORRUPT as exc:
            raise self._corrupt(exc) from None
        with raw:
            try:
                tf = tarfile.open(fileobj=raw, mode="r|*", bufsize=1 << 16)  # noqa: SIM115
            except _CORRUPT as exc:
                raise self._corrupt(exc) from None
            with tf:
                yield tf

    def iter_members(self, predicate: Predicate | None = None) -> Iterator[tuple[str, bytes]]:
        """One sequential pass (``tarfile.open(..., "r|*")``); memory is one member at a time."""
        entries: list[_Entry] = []
        name = ""
        try:
            with self._stream() as tf:
                for info in tf:
                    if not info.isfile():
                        continue
                    name = info.name
                    entries.append(_Entry(name, info.offset_data, info.size))
                    if predicate is not None and not predicate(name):
                        continue
                    fh = tf.extractfile(info)
                    if fh is None:  # pragma: no cover - isfile() members always have data
                        continue
                    data = fh.read()
                    if len(data) != info.size:
                        raise EOFError(f"member ends after {len(data)} of {info.size} bytes")
                    yield name, data
        except _CORRUPT as exc:
            raise self._corrupt(exc, name) from None
        if self._index is None:
            self._index = {e.name: e for e in entries}
            self._save_index(entries)

    # -- member index ---------------------------------------------------------------------
    def _index_file(self) -> Path:
        # keyed by content: an archive rewritten with its size and mtime kept must not reuse
        # the old member offsets (vheval.digest)
        key = f"{self.path.resolve()}|sha256:{file_sha256(self.path)}|{_INDEX_VERSION}"
        digest = hashlib.sha256(key.encode()).hexdigest()[:24]
        return cache_dir() / "archive-index" / f"{digest}.json"

    def _save_index(self, entries: list[_Entry]) -> None:
        try:
            target = self._index_file()
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps([[e.name, e.offset, e.size] for e in entries]))
            os.replace(tmp, target)
        except OSError:  # a read-only cache only costs speed
            pass

    def _load_index(self) -> dict[str, _Entry]:
        if self._index is not None:
            return self._index
        try:
            rows = json.loads(self._index_file().read_text())
            self._index = {r[0]: _Entry(r[0], int(r[1]), int(r[2])) for r in rows}
            return self._index
        except (OSError, ValueError, TypeError, IndexError):
            pass
        for _ in self.iter_members(lambda _n: False):
            pass
        return self._index or {}

    def names(self) -> list[str]:
        return list(self._load_index())

    def read_bytes(self, member: str) -> bytes:
        index = self._load_index()
        entry = index.get(member)
        if entry is None:
            raise DataError("member not found in the archive", path=self.describe(member))
        try:
            with _open_decompressed(self.path) as fh:
                fh.seek(entry.offset)
                data = fh.read(entry.size)
        except _CORRUPT as exc:
            raise self._corrupt(exc, member) from None
        if len(data) != entry.size:
            raise self._corrupt(EOFError(f"{len(data)} of {entry.size} bytes"), member)
        return data


def _open_decompressed(path: Path) -> IO[bytes]:
    """The uncompressed tar byte stream (seek decompresses forward)."""
    with path.open("rb") as raw:
        magic = raw.read(6)
    if magic.startswith(b"\x1f\x8b"):
        import gzip

        return cast(IO[bytes], gzip.open(path, "rb"))
    if magic.startswith(b"\xfd7zXZ"):
        return lzma.open(path, "rb")
    if magic.startswith(b"BZh"):
        import bz2

        return bz2.open(path, "rb")
    return path.open("rb")

"""Content digests of input files: what a cache or a reuse check keys a file-backed input by.

Size and mtime do not identify a file's content. ``touch -r`` restores the mtime of a file
rewritten at the same size, and a cache keyed by them then returned old results (issue 22,
item 10). :func:`file_sha256` hashes the bytes. Within one process it memoises the digest under
the file's full ``stat`` identity: device, inode, size, mtime and ctime. The kernel sets ctime on
every write and user code cannot set it back, so a rewritten file is hashed again.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["file_sha256"]

_MEMO: dict[tuple[str, int, int, int, int, int], str] = {}


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's content (streamed, memoised per stat identity; see module doc).

    Raises:
        OSError: the file cannot be read.
    """
    p = os.fspath(path)
    st = os.stat(p)
    key = (os.path.abspath(p), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
    digest = _MEMO.get(key)
    if digest is None:
        h = hashlib.sha256()
        with open(p, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        digest = _MEMO[key] = h.hexdigest()
    return digest

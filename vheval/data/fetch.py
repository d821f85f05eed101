"""``vheval data fetch``: download the official VirtualHome releases into a data root, verified.

All URLs, sizes and hashes are in :data:`RELEASES` (one table). Sizes and sha256 of the scene
graphs and resources are those of the 2019 release files (as distributed with the project's
shared data); the program dataset zip has no published hash, so its sha256 is recorded in
``<root>/fetch-lock.json`` on first download and verified on every later fetch.

Offline machines fail within seconds: every host is probed with a short connect timeout before
any download starts.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import urllib.error
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from vheval.errors import DataError, DownloadError

__all__ = ["RELEASES", "FetchResult", "Release", "fetch", "verify_file"]

_VH = "https://raw.githubusercontent.com/xavierpuigf/virtualhome/v1.0.0"
_PROGRAMS = ("http://virtual-home.org/release/programs/"
             "programs_processed_precond_nograb_morepreconds.zip")


@dataclass(frozen=True, slots=True)
class Release:
    """One file of the official releases."""

    target: str
    """Path under the data root."""
    url: str
    size: int | None
    """Expected size in bytes (None: unknown, recorded on first download)."""
    sha256: str | None
    """Expected sha256 (None: recorded in fetch-lock.json on first download)."""


def _r(target: str, size: int, sha: str) -> Release:
    return Release(target, f"{_VH}/{target}", size, sha)


#: every file ``vheval data fetch`` downloads: target path, URL, size, sha256
RELEASES: tuple[Release, ...] = (
    Release("programs_processed_precond_nograb_morepreconds.zip", _PROGRAMS, None, None),
    _r("example_graphs/TrimmedTestScene1_graph.json", 399134,
       "2f9eef40315f555d254f525b0240cb2e1f844a20bc8c0d3e4b30e8aee78b5718"),
    _r("example_graphs/TrimmedTestScene2_graph.json", 247467,
       "510248b67ec5501a85844dec2d07c7440b9078257b25853a29ef88d383d7b68e"),
    _r("example_graphs/TrimmedTestScene3_graph.json", 297510,
       "61a6780d394536585a01aaba84359e36228b8d584d02a3ba4e82c39c440e4478"),
    _r("example_graphs/TrimmedTestScene4_graph.json", 271604,
       "fa00f2fc15a4805a4f3b41745384f3343b11f9eb7b0a3570ca29da679dabac94"),
    _r("example_graphs/TrimmedTestScene5_graph.json", 383738,
       "cbc4f229abc695d5f15e0be384e7e0df7800c41f86b2f4a188c7966da9866f44"),
    _r("example_graphs/TrimmedTestScene6_graph.json", 288597,
       "3f79a0620d0aa67c44bfbf9ae012c9028e48ee37de7042978fa65bcf28da5415"),
    _r("example_graphs/TrimmedTestScene7_graph.json", 270195,
       "93ab64420d0da8b34e57ddefb1a8bb91aa5eadd02cd317c4940825b501f7cf2e"),
    _r("example_graphs/TestScene1_graph.json", 926921,
       "88373abc68561916f05182fda7de66bf8d11fdb4e80a4ee1f80abaf43925340a"),
    _r("example_graphs/TestScene2_graph.json", 481591,
       "a4f3e295df0b3d55523152396efd766cb2786c00f8db30dfa032397267a63a42"),
    _r("example_graphs/TestScene3_graph.json", 605148,
       "be3768f477a03af97a6ce3c8960e56b30dfe94c486b84ac33b5f93abd7dde83c"),
    _r("example_graphs/TestScene4_graph.json", 627552,
       "e7def025786eec790bcbaa3fb18f62e1e4b7503e0889b002f62647b5473a8818"),
    _r("example_graphs/TestScene5_graph.json", 776308,
       "fa1ef60b7bd675dcf5ac77c3b5b5d6a51e991440f449ed490a4df6e49b886a97"),
    _r("example_graphs/TestScene6_graph.json", 587632,
       "9fe5c28da75c6640805cc826477290e3bf0120ffc0451e768ce25034bbb2c19b"),
    _r("example_graphs/TestScene7_graph.json", 603234,
       "a46efb55b899605bfd88e0ec028cec3662452561372649f1ee4b9e8fb317511a"),
    _r("resources/class_name_equivalence.json", 4619,
       "41db21139e59003bcd53e170cac6b45d5ac792f59d6272ecbaf8c23337c61a3f"),
    _r("resources/properties_data.json", 28335,
       "d0ce21fdeb9d48839aa2c887c48c524b37677b8f8d8337e799632a66b1f738a4"),
    _r("resources/object_states.json", 17044,
       "c517dca88abe741d7dfcb2ff1cc05f21d5e24d0f80b184a954e505e6a15e7807"),
    _r("resources/object_script_placing.json", 244153,
       "9b625263a67bae8c23ff20ee4c04430fd324a495f55e378c013e73baf2efa67e"),
)

LOCK_FILE = "fetch-lock.json"


@dataclass(frozen=True, slots=True)
class FetchResult:
    """What happened to one release file."""

    target: str
    status: str
    """``"downloaded"``, ``"present"`` (already there and verified)."""
    size: int
    sha256: str


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def verify_file(path: Path, size: int | None, sha256: str | None) -> str | None:
    """None when ``path`` has the expected size and hash; otherwise the reason it does not."""
    if not path.is_file():
        return "missing"
    actual = path.stat().st_size
    if size is not None and actual != size:
        return f"size {actual} bytes, expected {size}"
    if sha256 is not None:
        digest = _sha256(path)
        if digest != sha256:
            return f"sha256 {digest}, expected {sha256}"
    return None


def _probe(urls: list[str], timeout: float) -> None:
    """Fail fast (seconds) when a host cannot be reached."""
    parts = [u for u in map(urlsplit, urls) if u.scheme in ("http", "https")]
    for host, port in sorted({(u.hostname or "", u.port or (443 if u.scheme == "https" else 80))
                              for u in parts}):
        try:
            socket.create_connection((host, port), timeout=timeout).close()
        except OSError as exc:
            raise DownloadError(
                f"cannot reach {host}:{port} ({exc.__class__.__name__}: {exc}); vheval data fetch "
                "needs internet access",
                hint="run it on a machine with internet and copy the data root, or point --data "
                "at an existing copy (e.g. ../shared/virtualhome)",
            ) from None


def _download(url: str, dest: Path, timeout: float,
              progress: Callable[[str, int, int | None], None] | None) -> None:
    tmp = dest.with_name(dest.name + ".part")
    dest.parent.mkdir(parents=True, exist_ok=True)
    try:
        with urllib.request.urlopen(url, timeout=timeout) as resp, tmp.open("wb") as out:
            total = resp.headers.get("Content-Length")
            n = 0
            for chunk in iter(lambda: resp.read(1 << 20), b""):
                out.write(chunk)
                n += len(chunk)
                if progress is not None:
                    progress(dest.name, n, int(total) if total else None)
    except (urllib.error.URLError, OSError) as exc:
        tmp.unlink(missing_ok=True)
        raise DownloadError(f"{url}: download failed: {exc}",
                            hint="check the connection and run `vheval data fetch` again") from None
    os.replace(tmp, dest)


def fetch(
    root: str | Path,
    *,
    timeout: float = 5.0,
    releases: tuple[Release, ...] = RELEASES,
    progress: Callable[[str, int, int | None], None] | None = None,
) -> list[FetchResult]:
    """Download every release file missing or wrong under ``root`` and verify it.

    Raises:
        DataError: a host is unreachable (within ``timeout`` seconds), a download fails, or a
            file does not match its size/hash (the bad file is removed).
    """
    base = Path(root).expanduser()
    lock_path = base / LOCK_FILE
    lock: dict[str, dict[str, object]] = {}
    if lock_path.is_file():
        try:
            lock = json.loads(lock_path.read_text())
        except ValueError:
            lock = {}
    todo: list[Release] = []
    results: list[FetchResult] = []
    for rel in releases:
        pinned = lock.get(rel.target, {})
        sha = rel.sha256 or (str(pinned["sha256"]) if "sha256" in pinned else None)
        path = base / rel.target
        if path.is_file() and verify_file(path, rel.size, sha) is None:
            results.append(FetchResult(rel.target, "present", path.stat().st_size,
                                       sha or _sha256(path)))
        else:
            todo.append(rel)
    if todo:
        _probe([r.url for r in todo], timeout)
    for rel in todo:
        path = base / rel.target
        _download(rel.url, path, timeout, progress)
        pinned = lock.get(rel.target, {})
        sha = rel.sha256 or (str(pinned["sha256"]) if "sha256" in pinned else None)
        why = verify_file(path, rel.size, sha)
        if why is not None:
            path.unlink(missing_ok=True)
            raise DataError(f"downloaded file does not match the release: {why}", path=path,
                            hint=f"the release at {rel.url} changed or the download was "
                            "corrupted; try again, or report it")
        digest = _sha256(path)
        lock[rel.target] = {"url": rel.url, "size": path.stat().st_size, "sha256": digest}
        results.append(FetchResult(rel.target, "downloaded", path.stat().st_size, digest))
    base.mkdir(parents=True, exist_ok=True)
    lock_path.write_text(json.dumps(lock, indent=1, sort_keys=True) + "\n")
    return results

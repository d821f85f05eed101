"""SPICE through pycocoevalcap's spice-1.0.jar, only when Stanford CoreNLP 3.6.0 is present.

spice-1.0.jar needs ``stanford-corenlp-3.6.0.jar`` and ``stanford-corenlp-3.6.0-models.jar``;
pycocoevalcap downloads them into site-packages on first use (and raises offline, which hides
every other metric in ``COCOEvalCap.evaluate``). vheval never downloads while scoring: it looks for
the jars in ``$VHEVAL_CORENLP_DIR`` or ``<cache_dir>/corenlp-3.6.0`` (``vheval setup spice`` puts
them there), or where pycocoevalcap itself would have put them, and otherwise reports SPICE as
unavailable (``None``), with the reason. Never 0, never a hang.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import tempfile
import urllib.error
import urllib.request
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vheval.errors import DownloadError, VhevalError
from vheval.metrics import java as _java
from vheval.paths import cache_dir

__all__ = [
    "CORENLP_JARS",
    "SPICE_HOWTO",
    "SetupResult",
    "corenlp_dir",
    "score_spice",
    "setup_spice",
    "spice_command",
    "spice_unavailable_reason",
]

log = logging.getLogger(__name__)

#: the two jars spice-1.0.jar's manifest names
CORENLP_JARS = ("stanford-corenlp-3.6.0.jar", "stanford-corenlp-3.6.0-models.jar")
#: the one line that says how to enable SPICE
SPICE_HOWTO = ("SPICE needs Stanford CoreNLP 3.6.0: run `vheval setup spice` on a machine with "
               "internet, or set VHEVAL_CORENLP_DIR to a folder holding " + " and ".join(CORENLP_JARS))

#: Maven Central coordinates of the jars (the same 3.6.0 release as the CoreNLP 2015-12-09 zip)
_MAVEN = "https://repo1.maven.org/maven2/edu/stanford/nlp/stanford-corenlp/3.6.0/"
_URLS = {CORENLP_JARS[0]: _MAVEN + "stanford-corenlp-3.6.0.jar",
         CORENLP_JARS[1]: _MAVEN + "stanford-corenlp-3.6.0-models.jar"}
#: a class each jar must contain (a truncated or wrong file fails this before SPICE runs)
_MUST_CONTAIN = {CORENLP_JARS[0]: "edu/stanford/nlp/pipeline/StanfordCoreNLP.class",
                 CORENLP_JARS[1]: "edu/stanford/nlp/models/lexparser/englishPCFG.ser.gz"}


def _default_dir() -> Path:
    return cache_dir() / "corenlp-3.6.0"


def _has_jars(folder: Path) -> bool:
    return all((folder / j).is_file() for j in CORENLP_JARS)


def corenlp_dir() -> Path | None:
    """Where the CoreNLP 3.6.0 jars are, or None.

    Looks in ``$VHEVAL_CORENLP_DIR`` (only there, when set), else vheval's cache dir, else
    pycocoevalcap's ``spice/lib`` (where a previous pycocoevalcap run may have downloaded them).
    """
    explicit = os.environ.get("VHEVAL_CORENLP_DIR")
    if explicit:
        folder = Path(explicit).expanduser()
        return folder if _has_jars(folder) else None
    for folder in (_default_dir(), _java.pycocoevalcap_dir() / "spice" / "lib"):
        if _has_jars(folder):
            return folder
    return None


def spice_unavailable_reason() -> str | None:
    """Why SPICE cannot run here (None when it can)."""
    explicit = os.environ.get("VHEVAL_CORENLP_DIR")
    if corenlp_dir() is None:
        where = f"not in VHEVAL_CORENLP_DIR={explicit}" if explicit else "not installed"
        return f"Stanford CoreNLP 3.6.0 jars {where}. {SPICE_HOWTO}"
    return None


def spice_command(java: str, input_json: Path, output_json: Path, *, corenlp: Path,
                  spice_cache: Path) -> list[str]:
    """The java command vheval runs for SPICE.

    pycocoevalcap runs ``java -jar -Xmx8G spice-1.0.jar IN -cache C -out OUT -subset -silent``
    from site-packages, relying on the jar's manifest class path (``lib/...``). vheval runs the
    same main class with the same arguments and an explicit class path, so the CoreNLP jars can
    live outside site-packages.
    """
    spice_dir = _java.pycocoevalcap_dir() / "spice"
    libs = sorted(str(p) for p in (spice_dir / "lib").glob("*.jar") if p.name not in CORENLP_JARS)
    classpath = os.pathsep.join([str(spice_dir / "spice-1.0.jar"), *libs,
                                 *(str(corenlp / j) for j in CORENLP_JARS)])
    return [java, "-Xmx8G", "-cp", classpath, "edu.anu.spice.SpiceScorer", str(input_json),
            "-cache", str(spice_cache), "-out", str(output_json), "-subset", "-silent"]


CellInput = tuple[Sequence[str], Mapping[str, list[str]], Mapping[str, list[str]]]


def score_spice(cells: Sequence[CellInput], *, timeout_s: float | None = None
                ) -> list[tuple[float, tuple[float, ...]] | str]:
    """SPICE for many cells in one JVM run: ``(corpus, per-item)`` per cell, or the reason string.

    Inputs are PTB-tokenized (as pycocoevalcap's COCOEvalCap gives them). The corpus value of a
    cell is ``np.mean`` of its items' ``All.f`` in sorted-id order, as pycocoevalcap computes it.
    """
    corenlp = corenlp_dir()
    if corenlp is None:
        return [spice_unavailable_reason() or SPICE_HOWTO] * len(cells)
    payload: list[dict[str, object]] = []
    index: list[tuple[int, str]] = []
    for c, (ids, gts, res) in enumerate(cells):
        for k in ids:
            index.append((c, k))
            payload.append({"image_id": len(payload), "test": res[k][0], "refs": gts[k]})
    limit = timeout_s if timeout_s is not None else 600.0 + 2.0 * len(payload)
    tmp = _java.java_tmp_dir()
    spice_cache = cache_dir() / "spice-cache"
    spice_cache.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=tmp, prefix="spice-") as work:
        in_file, out_file = Path(work) / "in.json", Path(work) / "out.json"
        in_file.write_text(json.dumps(payload), encoding="utf-8")
        cmd = spice_command(_java.java_executable(), in_file, out_file, corenlp=corenlp,
                            spice_cache=spice_cache)
        try:
            proc = subprocess.run(cmd, cwd=work, capture_output=True, timeout=limit, check=False)
        except subprocess.TimeoutExpired:
            why = f"SPICE timed out after {limit:.0f} s"
            log.warning(why)
            return [why] * len(cells)
        if proc.returncode != 0 or not out_file.is_file():
            why = (f"SPICE failed (exit {proc.returncode}): "
                   + proc.stderr.decode("utf-8", "replace")[-500:])
            log.warning(why)
            return [why] * len(cells)
        results = json.loads(out_file.read_text(encoding="utf-8"))
    f_by_pos = {int(r["image_id"]): _float(r["scores"]["All"]["f"]) for r in results}
    per_cell: list[dict[str, float]] = [{} for _ in cells]
    for pos, (c, k) in enumerate(index):
        per_cell[c][k] = f_by_pos[pos]
    out: list[tuple[float, tuple[float, ...]] | str] = []
    for (ids, _, _), scores in zip(cells, per_cell, strict=True):
        corpus = float(np.mean(np.array([scores[k] for k in sorted(ids)])))
        out.append((corpus, tuple(scores[k] for k in ids)))
    return out


def _float(value: object) -> float:
    # pycocoevalcap's Spice.float_convert: anything non-numeric becomes NaN
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return float("nan")


# --------------------------------------------------------------------------- setup


@dataclass(frozen=True, slots=True)
class SetupResult:
    """What ``vheval setup spice`` installed."""

    folder: Path
    """where the jars are"""
    sha256: dict[str, str]
    """jar name -> sha256 of the installed file (also written to ``hashes.json``)"""
    downloaded: bool
    """False when the jars were already there and verified"""


def setup_spice(dest: Path | None = None, *, timeout_s: float = 20.0) -> SetupResult:
    """Fetch the CoreNLP 3.6.0 jars from Maven Central into vheval's cache, checking hashes.

    Each jar is checked against the SHA-1 that Maven Central publishes next to it and must
    contain a known CoreNLP entry; only then is it moved into place. Offline this fails fast
    (``timeout_s`` per connection) with a message saying how to install the jars by hand.

    Raises:
        VhevalError: download failed (offline...), or a hash did not match.
    """
    folder = dest or _default_dir()
    folder.mkdir(parents=True, exist_ok=True)
    if _has_jars(folder) and all(_valid_jar(folder / j) for j in CORENLP_JARS):
        return SetupResult(folder, _write_hashes(folder), downloaded=False)
    for jar in CORENLP_JARS:
        url = _URLS[jar]
        try:
            expected = _fetch_text(url + ".sha1", timeout_s).split()[0].strip().lower()
            part = folder / (jar + ".part")
            sha1 = _download(url, part, timeout_s)
        except (urllib.error.URLError, OSError, TimeoutError) as exc:
            raise DownloadError(
                f"could not download {url}: {exc}",
                hint=f"on a machine with internet run `vheval setup spice`, or copy {jar} (from "
                "https://nlp.stanford.edu/software/stanford-corenlp-full-2015-12-09.zip) into "
                f"{folder} or a folder named by VHEVAL_CORENLP_DIR") from None
        if sha1 != expected:
            part.unlink(missing_ok=True)
            raise VhevalError(f"{jar}: SHA-1 {sha1} does not match Maven Central's {expected}")
        if not _valid_jar(part, jar):
            part.unlink(missing_ok=True)
            raise VhevalError(f"{jar}: downloaded file is not the CoreNLP jar expected")
        part.replace(folder / jar)
    return SetupResult(folder, _write_hashes(folder), downloaded=True)


def _fetch_text(url: str, timeout_s: float) -> str:
    with urllib.request.urlopen(url, timeout=timeout_s) as resp:
        return str(resp.read().decode("ascii"))


def _download(url: str, target: Path, timeout_s: float) -> str:
    sha1 = hashlib.sha1()
    with urllib.request.urlopen(url, timeout=timeout_s) as resp, target.open("wb") as fh:
        while chunk := resp.read(1 << 20):
            sha1.update(chunk)
            fh.write(chunk)
    return sha1.hexdigest()


def _valid_jar(path: Path, name: str | None = None) -> bool:
    try:
        with zipfile.ZipFile(path) as zf:
            return _MUST_CONTAIN[name or path.name] in zf.namelist()
    except (zipfile.BadZipFile, OSError, KeyError):
        return False


def _write_hashes(folder: Path) -> dict[str, str]:
    hashes = {}
    for jar in CORENLP_JARS:
        h = hashlib.sha256()
        with (folder / jar).open("rb") as fh:
            while chunk := fh.read(1 << 20):
                h.update(chunk)
        hashes[jar] = h.hexdigest()
    (folder / "hashes.json").write_text(json.dumps(hashes, indent=2) + "\n", encoding="utf-8")
    return hashes

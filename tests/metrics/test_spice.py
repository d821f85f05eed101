"""SPICE: unavailable without CoreNLP (None + reason, never 0, never a hang), the exact command
vheval would run, and ``setup_spice``'s hash checks (network patched out)."""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from pathlib import Path
from typing import Any, Self

import pytest

from vheval.errors import VhevalError
from vheval.metrics import java as J
from vheval.metrics import score_grid_detailed, score_text
from vheval.metrics import spice as S


@pytest.fixture
def no_corenlp(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    empty = tmp_path / "corenlp"
    empty.mkdir()
    monkeypatch.setenv("VHEVAL_CORENLP_DIR", str(empty))
    return empty


def _fake_jars(folder: Path) -> None:
    for jar in S.CORENLP_JARS:
        (folder / jar).write_bytes(b"not really a jar")


def test_unavailable_reason_says_how_to_enable(no_corenlp: Path) -> None:
    assert S.corenlp_dir() is None
    reason = S.spice_unavailable_reason()
    assert reason is not None
    assert "vheval setup spice" in reason and "VHEVAL_CORENLP_DIR" in reason
    assert str(no_corenlp) in reason


def test_found_in_explicit_dir(no_corenlp: Path) -> None:
    _fake_jars(no_corenlp)
    assert S.corenlp_dir() == no_corenlp
    assert S.spice_unavailable_reason() is None


def test_found_in_cache_dir(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("VHEVAL_CORENLP_DIR", raising=False)
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path))
    folder = tmp_path / "corenlp-3.6.0"
    folder.mkdir()
    _fake_jars(folder)
    assert S.corenlp_dir() == folder


def test_exact_command_line(tmp_path: Path) -> None:
    spice_dir = J.pycocoevalcap_dir() / "spice"
    cmd = S.spice_command("/usr/bin/java", tmp_path / "in.json", tmp_path / "out.json",
                          corenlp=tmp_path / "nlp", spice_cache=tmp_path / "cache")
    cp = cmd[3].split(os.pathsep)
    assert cmd[:3] == ["/usr/bin/java", "-Xmx8G", "-cp"]
    assert cmd[4:] == ["edu.anu.spice.SpiceScorer", str(tmp_path / "in.json"),
                       "-cache", str(tmp_path / "cache"), "-out", str(tmp_path / "out.json"),
                       "-subset", "-silent"]
    assert cp[0] == str(spice_dir / "spice-1.0.jar")
    assert cp[-2:] == [str(tmp_path / "nlp" / j) for j in S.CORENLP_JARS]
    libs = {Path(p).name for p in cp[1:-2]}
    assert {"SceneGraphParser-1.0.jar", "lmdbjni-0.4.6.jar", "Meteor-1.5.jar"} <= libs
    # the same main class and options as pycocoevalcap's `java -jar spice-1.0.jar ...`
    with zipfile.ZipFile(spice_dir / "spice-1.0.jar") as zf:
        manifest = zf.read("META-INF/MANIFEST.MF").decode()
    assert "Main-Class: edu.anu.spice.SpiceScorer" in manifest


@pytest.mark.java
def test_spice_none_never_hides_the_others(no_corenlp: Path) -> None:
    got = score_grid_detailed({"x": ({"a": ["walk to kitchen"], "b": ["grab cup"]},
                                     {"a": "walk kitchen", "b": "grab the cup"})},
                              metrics=None)["x"]
    assert got.corpus["SPICE"] is None
    assert "vheval setup spice" in got.unavailable["SPICE"]
    assert "SPICE" not in got.items
    assert all(got.corpus[k] is not None for k in got.corpus if k != "SPICE")
    assert list(got.corpus) == ["Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "METEOR", "ROUGE_L",
                                "CIDEr", "SPICE"]


@pytest.mark.java
def test_broken_corenlp_jars_give_none_not_a_failed_run(no_corenlp: Path) -> None:
    """With jars present the jar really runs; broken jars make SPICE None with the reason."""
    _fake_jars(no_corenlp)
    got = score_text({"a": ["walk to kitchen"]}, {"a": "walk kitchen"}, metrics="SPICE,Bleu_1")
    assert got["SPICE"] is None and got["Bleu_1"] is not None


@pytest.mark.java
def test_meteor_failure_keeps_the_others(monkeypatch: pytest.MonkeyPatch) -> None:
    """A METEOR JVM that cannot start makes METEOR None with its reason, not a crash."""
    broken = J.MeteorProcess(timeout_s=5.0, startup_timeout_s=0.0)
    monkeypatch.setattr(J, "meteor_command", lambda java: [java, "-version"])
    got = score_grid_detailed({"x": ({"a": ["walk to kitchen"]}, {"a": "walk kitchen"})},
                              metrics="METEOR,ROUGE_L", meteor=broken)["x"]
    assert got.corpus["METEOR"] is None and "METEOR process died" in got.unavailable["METEOR"]
    assert got.corpus["ROUGE_L"] is not None and got.corpus["ROUGE_L"] > 0


# --------------------------------------------------------------------------- setup


class _Resp(io.BytesIO):
    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _jar_bytes(entry: str) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr(entry, b"x")
    return buf.getvalue()


def _serve(monkeypatch: pytest.MonkeyPatch, files: dict[str, bytes],
           sha1: dict[str, str] | None = None) -> list[str]:
    asked: list[str] = []

    def urlopen(url: str, timeout: float) -> _Resp:
        asked.append(url)
        name = url.rsplit("/", 1)[1]
        if name.endswith(".sha1"):
            jar = name[:-5]
            digest = (sha1 or {}).get(jar) or hashlib.sha1(files[jar]).hexdigest()
            return _Resp(f"{digest}  {jar}".encode())
        return _Resp(files[name])

    monkeypatch.setattr(S.urllib.request, "urlopen", urlopen)
    return asked


def test_setup_downloads_checks_and_records_hashes(monkeypatch: pytest.MonkeyPatch,
                                                   tmp_path: Path) -> None:
    files = {jar: _jar_bytes(S._MUST_CONTAIN[jar]) for jar in S.CORENLP_JARS}
    asked = _serve(monkeypatch, files)
    result = S.setup_spice(tmp_path)
    assert result.downloaded and result.folder == tmp_path
    assert all(u.startswith("https://repo1.maven.org/") for u in asked)
    assert json.loads((tmp_path / "hashes.json").read_text()) == {
        jar: hashlib.sha256(files[jar]).hexdigest() for jar in S.CORENLP_JARS}
    assert S.setup_spice(tmp_path).downloaded is False  # already there: nothing fetched


def test_setup_rejects_a_hash_mismatch(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    files = {jar: _jar_bytes(S._MUST_CONTAIN[jar]) for jar in S.CORENLP_JARS}
    _serve(monkeypatch, files, sha1={S.CORENLP_JARS[0]: "0" * 40})
    with pytest.raises(VhevalError, match="does not match"):
        S.setup_spice(tmp_path)
    assert not any(tmp_path.glob("*.jar")) and not any(tmp_path.glob("*.part"))


def test_setup_rejects_a_wrong_jar(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _serve(monkeypatch, {jar: _jar_bytes("something/else") for jar in S.CORENLP_JARS})
    with pytest.raises(VhevalError, match="not the CoreNLP jar"):
        S.setup_spice(tmp_path)


def test_setup_offline_fails_fast_with_the_manual_fix(monkeypatch: pytest.MonkeyPatch,
                                                      tmp_path: Path) -> None:
    def offline(url: str, timeout: float) -> Any:
        raise S.urllib.error.URLError("[Errno -3] Temporary failure in name resolution")

    monkeypatch.setattr(S.urllib.request, "urlopen", offline)
    with pytest.raises(VhevalError) as err:
        S.setup_spice(tmp_path)
    assert "could not download" in str(err.value)
    assert "stanford-corenlp-full-2015-12-09.zip" in str(err.value)

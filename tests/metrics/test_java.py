"""The Java adapter: commands, temp dir, missing java, METEOR process restart/timeout/threads."""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import pytest

from vheval.errors import JavaError
from vheval.metrics import java as J
from vheval.metrics import score_text

FAKE = [sys.executable, str(Path(__file__).with_name("fake_meteor.py"))]


@pytest.fixture
def fake_meteor(monkeypatch: pytest.MonkeyPatch) -> J.MeteorProcess:
    monkeypatch.setattr(J, "meteor_command", lambda java: FAKE)
    proc = J.MeteorProcess(timeout_s=5.0, startup_timeout_s=0.0)
    yield proc
    proc.close()


def test_missing_java_names_the_fix(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_JAVA", "/nonexistent/java")
    with pytest.raises(JavaError) as err:
        J.java_executable()
    assert "scripts/ensure-java.sh" in str(err.value)
    assert "default-jre-headless" in str(err.value)
    with pytest.raises(JavaError, match="ensure-java"):
        score_text({"a": ["walk kitchen"]}, {"a": "walk kitchen"}, metrics="Bleu")


def test_missing_java_from_path(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("VHEVAL_JAVA", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(JavaError, match="Java runtime not found"):
        J.java_executable()


def test_commands_match_pycocoevalcap(tmp_path: Path) -> None:
    tok = J.tokenizer_command("java", tmp_path / "in.txt")
    assert tok[0] == "java" and tok[-1] == str(tmp_path / "in.txt")
    assert Path(tok[2]).name == "stanford-corenlp-3.4.1.jar" and Path(tok[2]).is_file()
    assert tok[3:6] == ["edu.stanford.nlp.process.PTBTokenizer", "-preserveLines", "-lowerCase"]
    from pycocoevalcap.meteor import meteor

    m = J.meteor_command("java")
    assert m[1:] == ["-jar", "-Xmx2G", meteor.METEOR_JAR, "-", "-", "-stdio", "-l", "en", "-norm"]


def test_temp_files_live_in_our_cache(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path))
    assert J.java_tmp_dir() == tmp_path / "java-tmp"
    assert J.java_tmp_dir().is_dir()
    assert tmp_path not in J.pycocoevalcap_dir().parents


@pytest.mark.java
def test_tokenizer_leaves_no_files_anywhere(monkeypatch: pytest.MonkeyPatch,
                                            tmp_path: Path) -> None:
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path))
    site = J.pycocoevalcap_dir() / "tokenizer"
    before = set(site.iterdir())
    assert J.ptb_tokenize(["A man, riding a horse!", "", "..."]) == ["a man riding a horse", "", ""]
    assert set(site.iterdir()) == before
    assert list((tmp_path / "java-tmp").iterdir()) == []


def test_tokenizer_refuses_unnormalised_lines() -> None:
    with pytest.raises(ValueError, match="normalise"):
        J.ptb_tokenize(["a\nb"])


def test_meteor_protocol_and_reuse(fake_meteor: J.MeteorProcess) -> None:
    total, scores = fake_meteor.score([("a b", ["x"]), ("a b c", ["y"])])
    assert scores == [0.2, 0.3] and total == pytest.approx(0.5)
    fake_meteor.score([("a", ["x"])])
    assert fake_meteor.starts == 1


def test_meteor_restarts_after_death(fake_meteor: J.MeteorProcess) -> None:
    fake_meteor.score([("a", ["x"])])
    assert fake_meteor._proc is not None
    fake_meteor._proc.popen.kill()
    fake_meteor._proc.popen.wait()
    total, _ = fake_meteor.score([("a b", ["x"])])
    assert total == pytest.approx(0.2)
    assert fake_meteor.starts == 2


def test_meteor_dying_twice_is_a_clear_error(fake_meteor: J.MeteorProcess) -> None:
    with pytest.raises(JavaError, match="METEOR process died"):
        fake_meteor.score([("die", ["x"])])
    assert fake_meteor.starts == 2  # it was restarted once before giving up
    assert fake_meteor.score([("a", ["x"])])[0] == pytest.approx(0.1)  # usable again


def test_meteor_timeout_kills_and_recovers(fake_meteor: J.MeteorProcess) -> None:
    with pytest.raises(JavaError, match="timed out"):
        fake_meteor.score([("hang", ["x"])], timeout_s=0.5)
    assert not fake_meteor.alive
    assert fake_meteor.score([("a b c", ["x"])])[0] == pytest.approx(0.3)


def test_meteor_is_thread_safe(fake_meteor: J.MeteorProcess) -> None:
    results: dict[int, float] = {}

    def work(i: int) -> None:
        words = " ".join(["w"] * (i + 1))
        results[i] = fake_meteor.score([(words, ["r"])] * 20)[0]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == {i: pytest.approx(20 * (i + 1) / 10) for i in range(8)}
    assert fake_meteor.starts == 1


def _child_writes_stderr(text: str) -> None:
    import subprocess
    import sys

    subprocess.run([sys.executable, "-c", f"import sys; sys.stderr.write({text!r})"], check=True)


def test_child_stderr_is_hidden_unless_verbose(capfd: pytest.CaptureFixture[str]) -> None:
    with J.java_chatter_hidden():
        _child_writes_stderr("PTBTokenizer tokenized 12 tokens\n")
    assert "PTBTokenizer" not in capfd.readouterr().err
    with J.java_chatter_hidden(verbose=True):
        _child_writes_stderr("PTBTokenizer tokenized 12 tokens\n")
    assert "PTBTokenizer tokenized 12 tokens" in capfd.readouterr().err


def test_hidden_chatter_is_shown_when_the_block_fails(capfd: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(RuntimeError), J.java_chatter_hidden():
        _child_writes_stderr("Exception in thread main: bad jar\n")
        raise RuntimeError("tokenizer failed")
    assert "bad jar" in capfd.readouterr().err


@pytest.mark.java
def test_naive_pycocoevalcap_loop_prints_no_java_chatter(capfd: pytest.CaptureFixture[str]) -> None:
    from vheval.bench.metrics import naive_scores

    cells = {"c0": ({"a": ["walk to the kitchen"], "b": ["grab a cup"]},
                    {"a": "walk kitchen", "b": "grab cup"})}
    scores = naive_scores(cells)
    assert scores["c0"]["Bleu_1"][0] > 0
    assert "PTBTokenizer" not in capfd.readouterr().err


def test_meteor_repeated_items_are_answered_from_memo(fake_meteor: J.MeteorProcess,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    first = fake_meteor.score([("a b", ["x"]), ("a b c", ["y"])])
    fake_meteor.close()
    # no JVM can start now: a repeated request must come from the remembered answers
    monkeypatch.setattr(J, "meteor_command", lambda java: ["/nonexistent/meteor"])
    assert fake_meteor.score([("a b", ["x"]), ("a b c", ["y"])]) == first
    assert fake_meteor.starts == 1 and not fake_meteor.alive
    # a new combination of known items needs only the EVAL answer: the JVM is asked again
    monkeypatch.setattr(J, "meteor_command", lambda java: FAKE)
    total, scores = fake_meteor.score([("a b c", ["y"]), ("a b", ["x"]), ("a b", ["x"])])
    assert scores == [0.3, 0.2, 0.2] and total == pytest.approx(0.7)
    assert fake_meteor.starts == 2

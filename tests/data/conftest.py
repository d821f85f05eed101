"""Fixtures for the data tests: reference reads of the shared archive and small synthetic roots."""

from __future__ import annotations

import json
import tarfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from vheval.data.graphs import clear_graph_cache

from .archives import write_tar

PROGRAM_TXT = (
    "programs_processed_precond_nograb_morepreconds/executable_programs/TrimmedTestScene1_graph/"
    "results_intentions_march-13-18/file628_2.txt"
)
GRAPH_JSON = PROGRAM_TXT.replace("executable_programs", "init_and_final_graphs").replace(
    ".txt", ".json")


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory: pytest.TempPathFactory,
                    monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Each test gets its own vheval cache (archive indexes) and a clean graph cache."""
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path_factory.mktemp("cache")))
    clear_graph_cache()
    yield
    clear_graph_cache()


@pytest.fixture(scope="session")
def tar_reference(program_archive: Path) -> dict[str, bytes]:
    """Bytes of two members as the standard library's tarfile (random access mode) reads them."""
    with tarfile.open(program_archive, "r:xz") as tf:
        out = {}
        for name in (PROGRAM_TXT, GRAPH_JSON):
            fh = tf.extractfile(name)
            assert fh is not None
            out[name] = fh.read()
    return out


@pytest.fixture(scope="session")
def tar_names(program_archive: Path) -> list[str]:
    """File members of the shared archive in archive order, per tarfile."""
    with tarfile.open(program_archive, "r:xz") as tf:
        return [m.name for m in tf.getmembers() if m.isfile()]



def tiny_dataset() -> dict[str, bytes]:
    """A two-program dataset in the official layout (graphs are tiny but well-formed)."""
    graph = {"nodes": [{"id": 1, "class_name": "kitchen", "category": "Rooms",
                        "properties": [], "states": []},
                       {"id": 2, "class_name": "character", "category": "Characters",
                        "properties": [], "states": []}],
             "edges": [{"from_id": 2, "relation_type": "INSIDE", "to_id": 1}]}
    base = "programs_processed_precond_nograb_morepreconds"
    out: dict[str, bytes] = {}
    for pid in ("1_1", "2_1"):
        rel = f"TrimmedTestScene1_graph/batch/file{pid}"
        out[f"{base}/executable_programs/{rel}.txt"] = (
            f"Walk {pid}\nGo to the kitchen.\n\n\n[WALK] <kitchen> (1.1)\n").encode()
        out[f"{base}/init_and_final_graphs/{rel}.json"] = json.dumps(
            {"init_graph": graph, "final_graph": graph}).encode()
    return out


@pytest.fixture
def tiny_files() -> dict[str, bytes]:
    """The two-program dataset of :func:`tiny_dataset`."""
    return tiny_dataset()


@pytest.fixture
def make_tar() -> Callable[..., Path]:
    """:func:`write_tar`, for tests that build archives."""
    return write_tar


@pytest.fixture(scope="session")
def members() -> tuple[str, str]:
    """(program text member, its init_and_final_graphs member) in the shared archive."""
    return PROGRAM_TXT, GRAPH_JSON

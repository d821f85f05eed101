"""Fixtures for the interpreter tests: the fidelity report is computed once per session."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vheval.bench.interpreter import FidelityReport, evaluate_fidelity
from vheval.bench.peer import Peer, load_peer
from vheval.errors import ConfigError


@pytest.fixture(scope="session")
def peer() -> Peer | None:
    """The peer executor (virtualhome-eval 0.1.1), or None when it is not installed.

    CI installs it (``make install-test``): there its absence fails the peer tests instead of
    skipping them.
    """
    try:
        return load_peer()
    except ConfigError:
        return None


@pytest.fixture(scope="session")
def fidelity(shared_vh: Path, program_archive: Path, peer: Peer | None) -> FidelityReport:
    """Every reference record executed under its profile (one streaming pass of the archive);
    with the peer installed, every vh-current record also runs in (node_id) form in both."""
    if not program_archive.is_file():
        pytest.skip(f"program archive not found: {program_archive}")
    goals = json.loads((shared_vh / "eai" / "task_state_LTL_formula_accurate.json").read_text())
    return evaluate_fidelity(shared_vh, goals=goals, peer=peer)


@pytest.fixture(scope="session")
def scene_graphs(shared_vh: Path) -> dict[int, dict[str, Any]]:
    """The seven TrimmedTestScene graphs (JSON)."""
    out = {}
    for k in range(1, 8):
        path = shared_vh / "example_graphs" / f"TrimmedTestScene{k}_graph.json"
        out[k] = json.loads(path.read_text())
    return out


@pytest.fixture(scope="session")
def equivalence(shared_vh: Path) -> dict[str, list[str]]:
    """class_name_equivalence.json."""
    data: dict[str, list[str]] = json.loads(
        (shared_vh / "resources" / "class_name_equivalence.json").read_text())
    return data

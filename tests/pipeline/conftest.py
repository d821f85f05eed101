"""Fixtures for pipeline tests."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest


@pytest.fixture(scope="session")
def scene1(shared_vh: Path) -> tuple[Path, dict[str, Any]]:
    """TrimmedTestScene1 (path, graph JSON) from the shared VirtualHome data."""
    path = shared_vh / "example_graphs" / "TrimmedTestScene1_graph.json"
    return path, json.loads(path.read_text())

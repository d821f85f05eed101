"""Id modes: bare ``(N)`` is node N by default (the reference's reading); class grounding is an
explicit, recorded choice (issue 11 section 1)."""

from __future__ import annotations

from typing import Any

import pytest

from vheval.env import EnvGraph, Simulator, execute
from vheval.env.semantics import check_id_mode
from vheval.errors import ConfigError
from vheval.pipeline.config import RunConfig


@pytest.fixture()
def scene1(scene_graphs: dict[int, dict[str, Any]]) -> EnvGraph:
    return EnvGraph.from_dict(scene_graphs[1])


def test_node_mode_reads_the_node_id_and_warns_on_a_name_mismatch(scene1: EnvGraph) -> None:
    res = execute("[WALK] <computer> (417)\n[SWITCHON] <computer> (417)", scene1,
                  semantics="vh-current")
    assert res.executable and res.id_mode == "node"
    assert res.steps[1].node_ids == (417,)
    odd = execute("[WALK] <kitchen> (417)", scene1)
    assert odd.executable and any("417" in w for w in odd.warnings)
    missing = execute("[WALK] <computer> (999999)", scene1)
    assert (missing.first_failed_step, missing.error_category) == (0, "hallucinated_object")


def test_class_mode_grounds_instance_numbers(scene1: EnvGraph) -> None:
    res = execute("[WALK] <computer> (1)\n[SWITCHON] <computer> (1)", scene1, id_mode="class")
    assert res.executable and res.id_mode == "class"
    node = execute("[WALK] <computer> (1)\n[SWITCHON] <computer> (1)", scene1)
    assert (node.executable, node.first_failed_step) == (False, 1)


def test_simulator_reads_node_ids_by_default(scene1: EnvGraph) -> None:
    sim = Simulator(scene1)
    assert sim.step("[WALK] <computer> (417)").node_ids == (417,)
    assert Simulator(scene1, id_mode="class").step("[WALK] <computer> (1)").ok


def test_unknown_id_mode_is_a_config_error(scene1: EnvGraph) -> None:
    with pytest.raises(ConfigError, match="id mode"):
        check_id_mode("graph")
    with pytest.raises(ConfigError):
        execute("[WALK] <computer> (417)", scene1, id_mode="graph")


def test_runs_keep_class_grounding_and_their_hash() -> None:
    default = RunConfig.from_mapping({})
    assert default.id_mode == "class"
    assert "id_mode" not in default.identity()  # earlier run directories keep their names
    node = RunConfig.from_mapping({"id_mode": "node"})
    assert node.identity()["id_mode"] == "node"
    assert node.config_hash() != default.config_hash()
    assert default.to_json()["id_mode"] == "class"  # recorded in the manifest

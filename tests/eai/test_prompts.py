"""``vheval eai prompts`` equals eai-eval 1.0.5's generate_prompts, byte for byte, under one
hash seed (EAI's object and edge lists come out of Python sets)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vheval.eai.peer import eai_eval_path
from vheval.eai.prompts import action_goal_block, build_prompt
from vheval.eai.tasks import iter_tasks, load_task_set

SUBSET = ["27_2", "417_1", "850_1", "1003_2", "85_2", "198_1", "783_1", "137_2", "161_1",
          "156_1", "544_1", "563_1", "963_2"]

_EAI_SCRIPT = r'''
import json, os, sys
import virtualhome_eval
import virtualhome_eval.simulation.evolving_graph.utils as utils
from virtualhome_eval.simulation.evolving_graph.eval_utils import construct_planner
import virtualhome_eval.evaluation.action_sequencing.prompts.one_shot as one_shot
pkg = os.path.dirname(virtualhome_eval.__file__)
tasks = json.load(open(os.path.join(pkg, "resources", "virtualhome",
                                    "task_state_LTL_formula_accurate.json")))["scene_1"]
data = os.path.join(pkg, "dataset", "programs_processed_precond_nograb_morepreconds")
want, out = set(sys.argv[1].split(",")), {}
for title, files in tasks.items():
    for fid, entry in files.items():
        if fid not in want:
            continue
        g = entry["vh_goal"]
        nodes = [x for x in g["goal"] if "state" in x]
        edges = [x for x in g["goal"] if "relation_type" in x]
        mp, _, _, _, _ = construct_planner(utils.load_name_equivalence(),
            utils.load_properties_data(), utils.load_object_placing(), scenegraph_id=1,
            script_id=fid, dataset_root=data)
        _, _, ng, eg, ag, _ = mp.get_symbolic_goal_nl(nodes, edges, action_goals=g["actions"])
        objs, change, _ = mp.get_nl_goal_string()
        p = one_shot.prompt
        for k, v in (("<object_in_scene>", objs), ("<cur_change>", change), ("<node_goals>", ng),
                     ("<edge_goals>", eg), ("<action_goals>", ag)):
            p = p.replace(k, v)
        out[fid] = p
print(json.dumps(out))
'''


def test_action_goal_block_repeats_each_goal_as_eai_does() -> None:
    assert action_goal_block(["LOOKAT|WATCH", "DRINK"]) == (
        "The following action(s) should be included:\nLOOKAT or WATCH\nLOOKAT|WATCH\n"
        "DRINK\nDRINK\n-----------------\n")
    assert action_goal_block([]) == "There is no action requirement.\n"


@pytest.mark.peer
@pytest.mark.slow
def test_prompts_equal_eai_evals_under_one_hash_seed(shared_vh: Path) -> None:
    path = eai_eval_path()
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("eai-eval is not installed in CI (make install-test installs it)")
        pytest.skip("eai-eval 1.0.5 not installed (make install-test)")
    seed = "0"
    env = {**os.environ, "PYTHONPATH": str(path), "PYTHONHASHSEED": seed}
    ref = json.loads(subprocess.run([sys.executable, "-c", _EAI_SCRIPT, ",".join(SUBSET)],
                                    env=env, capture_output=True, text=True, check=True,
                                    timeout=600).stdout)
    mine_script = (
        "import json, sys\n"
        "from vheval.eai.tasks import load_task_set, iter_tasks\n"
        "from vheval.eai.prompts import build_prompt\n"
        f"ts = load_task_set({str(shared_vh)!r})\n"
        "print(json.dumps({t.spec.file_id: build_prompt(t) "
        "for t in iter_tasks(ts, set(sys.argv[1].split(',')))}))\n")
    mine = json.loads(subprocess.run([sys.executable, "-c", mine_script, ",".join(SUBSET)],
                                     env={**os.environ, "PYTHONHASHSEED": seed},
                                     capture_output=True, text=True, check=True,
                                     timeout=600).stdout)
    assert sorted(mine) == sorted(ref) == sorted(SUBSET)
    for fid in SUBSET:
        assert mine[fid] == ref[fid], fid


def test_prompt_lists_every_relevant_object_and_goal(shared_vh: Path) -> None:
    ts = load_task_set(shared_vh)
    task = next(iter_tasks(ts, {"27_2"}))
    prompt = build_prompt(task)
    assert "washing_machine, id: 1001" in prompt and "clothes_jacket is ON to washing_machine" in prompt
    assert "<object_in_scene>" not in prompt and prompt.endswith("Output:\n")
    view = task.view()
    assert {"washing_machine_1001", "character_65", "dining_room_201"} <= view.relevant_keys
    assert {i for _, i, _ in view.objects} == task.relevant  # the fast path, the same set

"""The terminal summary names the tables' aggregate the same way (issue 10, item 7).

"Average" is the unweighted mean over environments in both; the pooled row (every episode once)
is labelled as pooled, so two different numbers never share one name.
"""

from __future__ import annotations

import json
import random

from rich.console import Console

from vheval.pipeline.progress import summary_table
from vheval.report.frame import load_frame
from vheval.report.layouts import table2

from .conftest import make_records


def test_terminal_average_equals_table_average_and_pooled_is_labelled(make_run) -> None:
    rng = random.Random(3)
    # unequal environments: 2 vs 9 episodes, so the pooled mean differs from the Average
    records = (make_records(["env1"], [0], 2, rng, quality=0.1)
               + make_records(["env2"], [0], 9, rng, quality=0.9))
    run = make_run("a", sum="blip", apm="bart=ck/il", records=records)
    scores = json.loads((run / "scores.json").read_text())
    console = Console(width=200, record=True)
    console.print(summary_table(scores))
    text = console.export_text()
    lines = {line.split("│")[1].strip(): line for line in text.splitlines() if "│" in line}
    assert "Average" in lines and "all (pooled)" in lines and "all" not in lines

    def exec_cell(label: str) -> float:
        cells = [c.strip() for c in lines[label].split("│")]
        header = [c.strip() for c in next(t for t in text.splitlines()
                                          if "Exec" in t).split("┃")]
        return float(cells[header.index("Exec")])

    t2 = table2(load_frame([run]))
    j = [c.key for c in t2.columns].index("exec_rate")
    table_avg = t2.blocks[0].rows[0].cells[j].mean
    assert exec_cell("Average") == round(table_avg, 1)
    rows = {(r["env"], r["metric"]): r["value"] for r in scores["rows"]
            if r["split"] == "all" and r["target"] == "execution"}
    assert exec_cell("all (pooled)") == round(100 * rows[("all", "exec_rate")], 1)
    assert exec_cell("Average") != exec_cell("all (pooled)")
    assert "unweighted mean over environments" in " ".join(text.split())

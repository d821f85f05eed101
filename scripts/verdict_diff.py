#!/usr/bin/env python3
"""List every disagreement between vheval's executor and the reference verdict files.

Usage: scripts/verdict_diff.py [--data PATH] [--messages] [--json]

Prints one line per record whose executable / first_failed_step / n_steps differs (and, with
--messages, whose error string differs), then the summary (fidelity percentages).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vheval.bench.interpreter import evaluate_fidelity, find_data_root


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("--messages", action="store_true", help="also list error-string differences")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON only")
    args = ap.parse_args(argv)
    root = find_data_root(args.data)
    goals_path = root / "eai" / "task_state_LTL_formula_accurate.json"
    goals = json.loads(goals_path.read_text()) if goals_path.is_file() else None
    report = evaluate_fidelity(root, goals=goals)
    n_diff = 0
    if not args.json:
        for o in report.outcomes:
            bad = not o.agrees
            final_bad = (o.final_matches is not None and o.ref_final_matches is not None
                         and o.final_matches != o.ref_final_matches)
            msg_bad = args.messages and not o.ref_executable and o.error != o.ref_error
            if bad or final_bad or msg_bad:
                n_diff += 1
                print(f"{o.semantics} #{o.index + 1} {Path(o.program_file).stem}/"
                      f"{o.mutation or 'orig'}: ref exec={o.ref_executable} "
                      f"step={o.ref_first_failed_step} n={o.ref_n_steps} | ours "
                      f"exec={o.executable} step={o.first_failed_step} n={o.n_steps} "
                      f"[{o.error_category}]"
                      + (f" final ref={o.ref_final_matches} ours={o.final_matches}"
                         if final_bad else ""))
                if not o.ref_executable or not o.executable:
                    print(f"    ref:  {o.ref_error}\n    ours: {o.error}")
        for key, why in report.goal_failures:
            print(f"goal not reached by gold program {key}: {why}")
        print(f"{n_diff} disagreements")
    print(json.dumps(report.summary(), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Run eai-eval 1.0.5's VirtualHome action-sequencing code, as its CLI would (a script).

Usage: ``python peer_driver.py evaluate|prompts LLM_RESPONSE_PATH OUTPUT_DIR`` with the
eai-eval install first on ``PYTHONPATH``. It builds the ``args`` object that
``virtualhome_eval.agent_eval.agent_evaluation`` builds and calls the same
``evaluate_results`` / ``generate_prompts`` functions, with the same logging set-up, without
importing ``agent_eval`` itself: that module imports all four evaluation modes, and the three this
project does not run need scipy, lark, pddlgym... which eai-eval's action-sequencing path never
uses. Standard library only (it runs inside eai-eval's import path, not vheval's).
"""

import os
import sys
import types


def main() -> int:
    mode, llm_path, out = sys.argv[1], sys.argv[2], sys.argv[3]
    import virtualhome_eval
    from virtualhome_eval.log_config import setup_logging

    pkg = os.path.dirname(os.path.abspath(virtualhome_eval.__file__))

    a = types.SimpleNamespace()
    a.mode = "evaluate_results" if mode == "evaluate" else "generate_prompts"
    a.eval_type = "action_sequencing"
    a.resource_dir = os.path.join(pkg, "resources")
    a.dataset_dir = os.path.join(pkg, "dataset")
    a.evaluation_dir = os.path.join(pkg, "evaluation")
    a.llm_response_path = llm_path
    a.dataset = "virtualhome"
    a.output_dir = os.path.join(out, "virtualhome", a.mode, "action_sequencing")
    a.scene_id = 1
    a.num_workers = 1
    os.makedirs(a.output_dir, exist_ok=True)
    if mode == "evaluate":
        setup_logging(function_name="action_sequencing_eval")
        from virtualhome_eval.evaluation.action_sequencing.scripts.evaluate_results import (
            evaluate_results,
        )
        evaluate_results(a)
    else:
        setup_logging(function_name="action_sequencing_prompts")
        from virtualhome_eval.evaluation.action_sequencing.scripts.generate_prompts import (
            generate_prompts,
        )
        generate_prompts(a)
    return 0


if __name__ == "__main__":
    sys.exit(main())

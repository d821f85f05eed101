"""``vheval data build --benchmark vh7``: every dataset task in each of the seven apartments.

- Scene 1: each program runs in its own ``init_graph`` (the dataset's grounding).
- Scenes 2-7: graph ids are dropped and each ``(name, script_id)`` is re-bound to a node of
  ``TrimmedTestScene{k}_graph.json`` by class and class-name equivalence
  (:func:`vheval.env.ground_program`); EAI goal ids are mapped through the same binding.
- An episode is kept when its gold program executes there (``vh-dataset`` semantics); kept and
  dropped counts per scene, and why, are returned and saved in ``counts.json``.
- Split: whole task titles held out as ``novel``, chosen by ``random.Random(seed)``.

Output, under ``<benchmarks dir>/vh7/`` (:func:`vheval.paths.benchmarks_dir`: ``--out DIR``, else
``$VHEVAL_BENCHMARKS``, else ``benchmarks/`` in vheval's user data dir; never inside the input
data root unless ``--out`` says so, never in the repository): ``benchmark.json`` (episodes,
:meth:`Benchmark.to_json`), ``graphs.zip`` (the scene-1 ``init_and_final_graphs`` files,
deflated, random access) and ``counts.json``. ``vheval run --benchmark vh7`` reads the same
folder (``--benchmarks DIR`` / ``$VHEVAL_BENCHMARKS`` / the default).
"""

from __future__ import annotations

import json
import os
import random
import time
import zipfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from vheval.data._io import parse_json
from vheval.data.benchmark import Benchmark, EnvInfo
from vheval.data.episode import Episode, GraphRef
from vheval.data.goals import GoalSpec, load_goal_specs
from vheval.data.graphs import check_graph_shape, read_json, source_for
from vheval.data.layout import find_layout
from vheval.data.programs import ProgramFile, ProgramRecord, index_programs, parse_program_file
from vheval.data.resources import load_resources
from vheval.errors import ConfigError, DataError

__all__ = ["BuildReport", "build_benchmark", "build_vh7", "novel_titles", "target_dir"]

N_SCENES = 7
#: ``executable``: among the same-class candidates, take the binding that lets the gold run (the
#: dataset's own grounding searched the same way); ``first`` keeps 50 fewer episodes in scene 3.
GROUNDING: Final = "executable"


@dataclass(slots=True)
class BuildReport:
    """What a build kept and dropped, per environment and reason."""

    name: str
    path: Path
    counts_path: Path
    seed: int
    per_env: dict[str, dict[str, Any]] = field(default_factory=dict)
    kept: int = 0
    dropped: int = 0
    novel: int = 0
    seconds: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "path": str(self.path), "seed": self.seed,
                "kept": self.kept, "dropped": self.dropped, "novel": self.novel,
                "per_env": self.per_env, "seconds": round(self.seconds, 2)}


def novel_titles(titles: set[str], seed: int, fraction: float = 0.25) -> frozenset[str]:
    """Deterministic held-out titles: ``fraction`` of the sorted titles, sampled by ``seed``."""
    ordered = sorted(titles)
    k = max(1, round(len(ordered) * fraction)) if ordered else 0
    return frozenset(random.Random(seed).sample(ordered, k))


def build_benchmark(name: str, root: str | Path, *, seed: int = 0,
                    out: str | Path | None = None, force: bool = False) -> BuildReport:
    """Build a named benchmark from the data ``root`` into ``<out>/<name>/`` (only ``vh7`` is
    built; ``demo`` ships ready). ``out`` is the benchmarks folder (default
    :func:`vheval.paths.benchmarks_dir`); ``force`` writes into an existing ``<out>/<name>/``
    that vheval did not write."""
    if name != "vh7":
        raise ConfigError(f"cannot build benchmark {name!r}; expected 'vh7' (the demo benchmark "
                          "ships with vheval and needs no build)")
    return build_vh7(root, seed=seed, out_dir=target_dir(name, out, root=root, force=force))


#: files of a benchmark folder written before vheval marked its folders (still vheval's)
_LEGACY = ("benchmark.json", "counts.json")


def target_dir(name: str, out: str | Path | None = None, *, root: str | Path | None = None,
               force: bool = False) -> Path:
    """``<benchmarks dir>/<name>``, created, marked as vheval's and checked writable before any
    work.

    Raises:
        ConfigError: the folder is the data ``root`` (never written) or holds files vheval did
            not write (unless ``force``); it cannot be created or written (named, with the
            ``--out`` fix).
    """
    from vheval.fileio import claim_output_dir, mark_output_dir, same_file
    from vheval.paths import benchmarks_dir

    target = benchmarks_dir(out) / name
    if root is not None:
        for folder, what in ((benchmarks_dir(out), "--out"), (target, "the benchmark folder")):
            if same_file(folder, root):
                raise ConfigError(
                    f"{what} {folder} is the data root: vheval data build never writes into it",
                    hint="pass --out DIR outside the data root (`vheval run --benchmarks DIR` "
                         "then reads it), or leave --out out for vheval's user data dir")
    claim_output_dir(target, kind="benchmark", force=force, option="--out", legacy=_LEGACY,
                     inputs=[root])
    try:
        mark_output_dir(target, kind="benchmark")
        probe = target / f".write-probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(
            f"cannot write the {name} benchmark into {target}: {exc.strerror or exc}",
            hint="pass --out DIR (a writable folder; `vheval run --benchmarks DIR` then reads "
            "it) or set VHEVAL_BENCHMARKS",
        ) from None
    return target


def _map_goal(vh_goal: dict[str, Any], id_to_key: dict[int, tuple[str, int | None]],
              bindings: Any, char_src: int | None, char_dst: int) -> dict[str, Any] | None:
    """Re-express a goal's node ids in the new scene; None when a goal node has no binding."""
    def new_id(old: int) -> int | None:
        if char_src is not None and old == char_src:
            return char_dst
        key = id_to_key.get(old)
        return None if key is None else bindings.get(key)

    out: list[dict[str, Any]] = []
    for cond in vh_goal.get("goal", []):
        c = dict(cond)
        for f in ("id", "from_id", "to_id"):
            if f in c:
                nid = new_id(int(c[f]))
                if nid is None:
                    return None
                c[f] = nid
        out.append(c)
    return {"actions": list(vh_goal.get("actions", [])), "goal": out}


def build_vh7(root: str | Path, *, seed: int = 0, out_dir: Path | None = None) -> BuildReport:
    """Build vh7 from a data root holding the program dataset, 7 scene graphs and resources,
    into ``out_dir`` (default :func:`target_dir`: ``<benchmarks dir>/vh7``).

    Raises:
        DataError: a part of the data root is missing or malformed.
    """
    from vheval.env import EnvGraph, Goal, execute, ground_program
    from vheval.program import format_program, parse_program

    t0 = time.perf_counter()
    layout = find_layout(root)
    if layout.programs is None:
        raise DataError("no program dataset in the data root", path=layout.root,
                        hint="run `vheval data fetch` first")
    missing = [k for k in range(1, N_SCENES + 1) if layout.scene_graph(k) is None]
    if missing:
        raise DataError(f"missing scene graphs TrimmedTestScene{missing}_graph.json",
                        path=layout.graphs_dir or layout.root, hint="run `vheval data fetch`")
    if layout.resources_dir is None:
        raise DataError("missing resources/ (class_name_equivalence.json)", path=layout.root,
                        hint="run `vheval data fetch`")
    equivalence = {k: list(v) for k, v in load_resources(layout.resources_dir).equivalence.items()}
    goals: dict[tuple[int, str], GoalSpec] = (
        load_goal_specs(layout.goal_file) if layout.goal_file is not None else {})
    target = out_dir or target_dir("vh7")
    target.mkdir(parents=True, exist_ok=True)
    source = source_for(str(layout.programs.resolve()))
    index = index_programs(source)
    recs = {r.member: r for r in index.records if r.scene_number == 1 and r.graphs_member}
    by_graph = {r.graphs_member: r for r in recs.values()}
    files: dict[str, tuple[ProgramRecord, ProgramFile]] = {}
    counts: dict[str, Counter[str]] = {f"env{k}": Counter() for k in range(1, N_SCENES + 1)}
    episodes: list[Episode] = []
    char_of_init: dict[str, int | None] = {}

    zpath = target / "graphs.zip.part"
    with zipfile.ZipFile(zpath, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        def scene1(rec: ProgramRecord, data: bytes) -> None:
            pf = files[rec.member][1]
            where = source.describe(rec.graphs_member or "")
            try:
                doc = parse_json(data, where)
                init = check_graph_shape(doc["init_graph"], f"{where}[init_graph]")
            except (DataError, KeyError, TypeError) as exc:
                counts["env1"][f"bad_graph: {type(exc).__name__}"] += 1
                return
            g = EnvGraph.from_dict(init)
            char_of_init[rec.member] = g.character if g.character >= 0 else None
            spec = goals.get((1, rec.program_id))
            res = execute(pf.program_text, g, goal=None if spec is None else
                          Goal.from_eai(spec.vh_goal))
            if not res.executable:
                counts["env1"][f"dropped: {res.error_category}"] += 1
                return
            member = f"init_and_final_graphs/file{rec.program_id}.json"
            zf.writestr(member, data)
            counts["env1"]["kept"] += 1
            ref = GraphRef(str((target / "graphs.zip").resolve()), member, "init_graph")
            episodes.append(Episode(
                id=f"env1/file{rec.program_id}", env_id="env1", task_title=pf.title,
                description=pf.description, program_text=pf.program_text, graph=ref,
                goal=None if spec is None else spec.vh_goal,
                final_graph=GraphRef(ref.source, member, "final_graph"),
                source=source.describe(rec.member),
                meta={"scene": 1, "program_id": rec.program_id,
                      "gold_success": res.success}))

        # pass 1: program texts (small, kept); pass 2: graphs, one at a time (never all)
        for name, data in source.iter_members(lambda n: n in recs):
            try:
                files[name] = (recs[name], parse_program_file(data, source.describe(name)))
            except DataError:
                counts["env1"]["bad_program_file"] += 1
        for name, data in source.iter_members(lambda n: n in by_graph):
            if by_graph[name].member in files:
                scene1(by_graph[name], data)
    os.replace(zpath, target / "graphs.zip")

    # scenes 2-7: re-ground every (parsed) program in the trimmed scene graph
    envs: dict[str, EnvInfo] = {}
    for k in range(1, N_SCENES + 1):
        path = layout.scene_graph(k)
        geo = layout.geometry_graph(k)
        if path is None:  # checked above; keeps the type checker informed
            continue
        envs[f"env{k}"] = EnvInfo(f"env{k}", GraphRef(str(path.resolve())),
                                  None if geo is None else GraphRef(str(geo.resolve())))
        if k == 1:
            continue
        scene = EnvGraph.from_dict(check_graph_shape(read_json(path), str(path)))
        env = f"env{k}"
        for member, (rec, pf) in files.items():
            prog = parse_program(pf.program_text)
            grounded = ground_program(prog, scene, equivalence=equivalence,
                                      keep_graph_ids=False, strategy=GROUNDING)
            if not grounded.ok:
                counts[env]["dropped: hallucinated_object"] += 1
                continue
            res = execute(grounded.program, scene)
            if not res.executable:
                counts[env][f"dropped: {res.error_category}"] += 1
                continue
            spec = goals.get((1, rec.program_id))
            goal = None
            if spec is not None:
                id_to_key = {r.graph_id: (r.name, r.script_id) for s in prog.steps
                             for r in s.args if r.graph_id is not None}
                goal = _map_goal(spec.vh_goal, id_to_key, grounded.bindings,
                                 char_of_init.get(member), scene.character)
                if goal is None:
                    counts[env]["goal_unmapped"] += 1
            gold_success = None
            if goal is not None:
                gold_success = execute(grounded.program, scene,
                                       goal=Goal.from_eai(goal)).success
            counts[env]["kept"] += 1
            episodes.append(Episode(
                id=f"{env}/file{rec.program_id}", env_id=env, task_title=pf.title,
                description=pf.description,
                program_text=format_program(grounded.program).rstrip("\n"),
                graph=GraphRef(str(path.resolve())), goal=goal, final_graph=None,
                source=source.describe(rec.member),
                meta={"scene": k, "program_id": rec.program_id, "gold_success": gold_success,
                      "grounding_warnings": list(grounded.warnings)}))

    novel = novel_titles({e.task_title for e in episodes}, seed)
    episodes = [Episode(e.id, e.env_id, e.task_title, e.description, e.program_text, e.graph,
                        e.goal, e.final_graph, "novel" if e.task_title in novel
                        else "in-distribution", e.source, e.meta) for e in episodes]
    episodes.sort(key=lambda e: (int(e.env_id[3:]), e.id))
    report = BuildReport("vh7", target / "benchmark.json", target / "counts.json", seed)
    programs = len(files)
    for env, c in counts.items():
        dropped = {k.removeprefix("dropped: "): v for k, v in c.items()
                   if k.startswith(("dropped", "bad"))}
        report.per_env[env] = {
            "programs": programs, "kept": c["kept"], "dropped": sum(dropped.values()),
            "dropped_by_reason": dropped, "goal_unmapped": c["goal_unmapped"],
            "gold_success": sum(1 for e in episodes
                                if e.env_id == env and e.meta.get("gold_success") is True),
            "with_goal": sum(1 for e in episodes if e.env_id == env and e.goal is not None),
        }
    report.kept = len(episodes)
    report.dropped = sum(r["dropped"] for r in report.per_env.values())
    report.novel = sum(1 for e in episodes if e.split == "novel")
    bench = Benchmark("vh7", tuple(episodes), envs, str(layout.root.resolve()),
                      {"seed": seed, "novel_titles": sorted(novel), "semantics": "vh-dataset",
                       "grounding": GROUNDING,
                       "counts": report.per_env})
    tmp = target / "benchmark.json.part"
    tmp.write_text(json.dumps(bench.to_json(relative_to=target)))
    os.replace(tmp, report.path)
    report.seconds = time.perf_counter() - t0
    report.counts_path.write_text(json.dumps(report.to_json(), indent=1) + "\n")
    return report

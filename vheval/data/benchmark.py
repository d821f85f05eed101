"""Benchmarks: the episodes and environments a run evaluates.

- ``demo``: the embedded benchmark in ``fixtures/demo`` (authored by the project), read through
  the same loaders as the official data: program dataset (a ``.zip``), EAI goal specs, scene
  graphs, plus ``summaries.json`` (reference summaries) and ``splits.json`` (held-out titles).
- ``vh7``: built by ``vheval data build --benchmark vh7`` into ``<benchmarks dir>/vh7/``
  (:func:`vheval.paths.benchmarks_dir`: ``--out`` / ``--benchmarks``, ``$VHEVAL_BENCHMARKS``,
  else ``benchmarks/`` in the user data dir; never inside the input data root unless asked; see
  :mod:`vheval.data.build`), stored as one ``benchmark.json`` in the format of
  :meth:`Benchmark.to_json`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vheval.data.episode import Episode, GraphRef, Split
from vheval.data.goals import load_goal_specs
from vheval.data.graphs import read_json, source_for
from vheval.data.layout import DataLayout, find_layout
from vheval.data.programs import index_programs, iter_program_records
from vheval.errors import ConfigError, DataError
from vheval.paths import benchmarks_dir, data_root, demo_root

__all__ = [
    "BENCHMARKS",
    "SCHEMA_VERSION",
    "Benchmark",
    "EnvInfo",
    "benchmark_from_layout",
    "benchmark_path",
    "load_benchmark",
]

SCHEMA_VERSION = 1
BENCHMARKS = ("demo", "vh7")


@dataclass(frozen=True, slots=True)
class EnvInfo:
    """One environment (apartment) of a benchmark."""

    env_id: str
    """``"env1"`` .. ``"env7"``."""
    graph: GraphRef
    """The execution graph (``TrimmedTestScene{k}_graph.json``)."""
    geometry: GraphRef | None
    """The geometry graph with bounding boxes (``TestScene{k}_graph.json``), for rendering."""


@dataclass(frozen=True, slots=True)
class Benchmark:
    """A named set of episodes over a set of environments."""

    name: str
    episodes: tuple[Episode, ...]
    envs: dict[str, EnvInfo]
    root: str = ""
    """The data root it was read from (for resources: ``load_resources(root)``)."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Build provenance (seed, kept/dropped counts...)."""

    def to_json(self, *, relative_to: Path | None = None) -> dict[str, Any]:
        """A JSON-able dict; graph sources under ``relative_to`` are stored relative to it."""
        return {
            "schema_version": SCHEMA_VERSION,
            "name": self.name,
            "root": self.root,
            "meta": self.meta,
            "envs": {
                k: {"graph": _ref_out(e.graph, relative_to),
                    "geometry": None if e.geometry is None else _ref_out(e.geometry, relative_to)}
                for k, e in self.envs.items()
            },
            "episodes": [_episode_out(e, relative_to) for e in self.episodes],
        }

    @classmethod
    def from_json(cls, doc: Mapping[str, Any], *, base: Path, where: str) -> Benchmark:
        """Inverse of :meth:`to_json`; relative graph sources resolve against ``base``."""
        if doc.get("schema_version") != SCHEMA_VERSION:
            raise DataError(
                f"expected schema_version {SCHEMA_VERSION}, got {doc.get('schema_version')!r}",
                path=where,
                hint="rebuild it with `vheval data build`",
            )
        try:
            envs = {
                k: EnvInfo(k, _ref_in(v["graph"], base),
                           None if v.get("geometry") is None else _ref_in(v["geometry"], base))
                for k, v in doc["envs"].items()
            }
            episodes = tuple(_episode_in(e, base) for e in doc["episodes"])
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"malformed benchmark file ({type(exc).__name__}: {exc})", path=where,
                            hint="rebuild it with `vheval data build`") from None
        return cls(str(doc["name"]), episodes, envs, str(doc.get("root", "")),
                   dict(doc.get("meta", {})))


def _ref_out(ref: GraphRef, rel: Path | None) -> dict[str, str]:
    src = ref.source
    if rel is not None:
        try:
            src = Path(src).resolve().relative_to(rel.resolve()).as_posix()
        except ValueError:
            pass
    return {"source": src, "member": ref.member, "key": ref.key}


def _ref_in(d: Mapping[str, str], base: Path) -> GraphRef:
    src = Path(d["source"])
    return GraphRef(str(src if src.is_absolute() else (base / src).resolve()),
                    d.get("member", ""), d.get("key", ""))


def _episode_out(e: Episode, rel: Path | None) -> dict[str, Any]:
    return {
        "id": e.id, "env_id": e.env_id, "task_title": e.task_title,
        "description": e.description, "program_text": e.program_text,
        "graph": _ref_out(e.graph, rel), "goal": e.goal,
        "final_graph": None if e.final_graph is None else _ref_out(e.final_graph, rel),
        "split": e.split, "source": e.source, "meta": e.meta,
    }


def _episode_in(d: Mapping[str, Any], base: Path) -> Episode:
    split: Split = "novel" if d.get("split") == "novel" else "in-distribution"
    return Episode(
        id=str(d["id"]), env_id=str(d["env_id"]), task_title=str(d["task_title"]),
        description=str(d.get("description", "")), program_text=str(d["program_text"]),
        graph=_ref_in(d["graph"], base), goal=d.get("goal"),
        final_graph=None if d.get("final_graph") is None else _ref_in(d["final_graph"], base),
        split=split, source=str(d.get("source", "")), meta=dict(d.get("meta") or {}),
    )


def _env_id(scene: int) -> str:
    return f"env{scene}"


def _envs_of(layout: DataLayout) -> dict[str, EnvInfo]:
    envs: dict[str, EnvInfo] = {}
    for k in layout.scenes():
        g = layout.scene_graph(k)
        if g is None:
            continue
        geo = layout.geometry_graph(k)
        envs[_env_id(k)] = EnvInfo(_env_id(k), GraphRef(str(g.resolve())),
                                   None if geo is None else GraphRef(str(geo.resolve())))
    return envs


def benchmark_from_layout(
    layout: DataLayout,
    *,
    name: str,
    novel_titles: frozenset[str] = frozenset(),
    summaries: Mapping[str, list[str]] | None = None,
) -> Benchmark:
    """Episodes straight from a program dataset: each program in its own ``init_graph``.

    Goal specs attach by ``(scene, "N_M")``; ``summaries`` (episode id -> reference summaries)
    go to ``meta["reference_summaries"]``.
    """
    if layout.programs is None:
        raise DataError("no program dataset in the data root", path=layout.root,
                        hint=f"expected {layout.root}/programs_processed_precond_nograb_"
                        "morepreconds/ or its .zip/.tar.*")
    goals = load_goal_specs(layout.goal_file) if layout.goal_file is not None else {}
    source = source_for(str(layout.programs.resolve()))
    episodes: list[Episode] = []
    for rec, pf in iter_program_records(source, index_programs(source)):
        init = rec.init_graph
        if init is None:
            continue
        env = _env_id(rec.scene_number)
        eid = f"{env}/file{rec.program_id}"
        spec = goals.get((rec.scene_number, rec.program_id))
        meta: dict[str, Any] = {"scene": rec.scene_number, "program_id": rec.program_id,
                                "batch": rec.batch}
        if spec is not None:
            meta["tl_goal"] = spec.tl_goal
        if summaries is not None and eid in summaries:
            meta["reference_summaries"] = list(summaries[eid])
        episodes.append(Episode(
            id=eid, env_id=env, task_title=pf.title, description=pf.description,
            program_text=pf.program_text, graph=init,
            goal=None if spec is None else spec.vh_goal, final_graph=rec.final_graph,
            split="novel" if pf.title in novel_titles else "in-distribution",
            source=source.describe(rec.member), meta=meta,
        ))
    episodes.sort(key=lambda e: (int(e.env_id[3:]), e.id))
    return Benchmark(name, tuple(episodes), _envs_of(layout), str(layout.root.resolve()))


def benchmark_path(name: str, benchmarks: str | Path | None = None) -> Path:
    """Where a built benchmark is read from: ``<benchmarks dir>/<name>/benchmark.json``
    (:func:`vheval.paths.benchmarks_dir`)."""
    return benchmarks_dir(benchmarks) / name / "benchmark.json"


def _load_demo() -> Benchmark:
    root = demo_root()
    layout = find_layout(root)
    splits = read_json(root / "splits.json")
    summaries = read_json(root / "summaries.json")
    if not isinstance(splits, dict) or not isinstance(splits.get("novel_titles"), list):
        raise DataError("expected {'novel_titles': [...]}", path=root / "splits.json",
                        hint="regenerate with `python scripts/build_demo.py`")
    if not isinstance(summaries, dict):
        raise DataError("expected an object: episode id -> [summaries]",
                        path=root / "summaries.json")
    return benchmark_from_layout(layout, name="demo",
                                 novel_titles=frozenset(map(str, splits["novel_titles"])),
                                 summaries=summaries)


def load_benchmark(name: str = "demo", *, data: str | Path | None = None,
                   benchmarks: str | Path | None = None) -> Benchmark:
    """Load a benchmark by name: ``"demo"`` (embedded) or ``"vh7"`` (built by ``vheval data
    build`` into ``benchmarks``, see :func:`benchmark_path`).

    Args:
        name: ``demo`` or ``vh7``.
        data: the ``--data`` root, if given: it must exist; for ``vh7`` it must be the root the
            benchmark was built from; the embedded demo reads none, so it is refused there.
        benchmarks: the folder of built benchmarks (``vheval data build --out``).

    Raises:
        ConfigError: ``data`` does not exist, was given for the demo, or is not the root the
            built benchmark came from.
        DataError: unknown name, or ``vh7`` not built yet (the hint names the build command).
    """
    if name not in BENCHMARKS:
        raise DataError(f"unknown benchmark {name!r}; expected one of {', '.join(BENCHMARKS)}")
    root = None if data is None else data_root(data)  # a wrong --data is never ignored
    if name == "demo":
        if root is not None:
            raise ConfigError(
                f"the demo benchmark is embedded in vheval and reads no data root, but --data "
                f"{str(root)!r} was given",
                hint="drop --data to run the demo, or add --benchmark vh7 to evaluate on the "
                "benchmark built from that root (`vheval data build --benchmark vh7 --data ...`)",
            )
        return _load_demo()
    path = benchmark_path(name, benchmarks)
    if not path.is_file():
        out = "" if benchmarks is None else f" --out {benchmarks}"
        hint = (f"run `vheval data build --benchmark {name} --data "
                f"{root if root is not None else data_root(must_exist=False)}{out}`")
        legacy = (root if root is not None else data_root(must_exist=False)) / "benchmarks"
        if (legacy / name / "benchmark.json").is_file():
            hint += (f"; an earlier vheval built it inside the data root, at {legacy / name}: "
                     f"pass --benchmarks {legacy} to use that build")
        raise DataError(f"the {name} benchmark has not been built", path=path, hint=hint)
    bench = Benchmark.from_json(read_json(path), base=path.parent, where=str(path))
    if root is not None and bench.root and Path(bench.root).resolve() != root.resolve():
        raise ConfigError(
            f"{path} was built from the data root {bench.root}, not from --data {root}",
            hint=f"rebuild it from that root (`vheval data build --benchmark {name} --data "
            f"{root} --out DIR`, then pass --benchmarks DIR), or drop --data",
        )
    return bench

"""``vheval bench interpreter``: vheval against the peer executor, measured in the same run.

Both sides get the same records (the ``vh-current`` verdict records, written the EAI way with
``(node_id)`` ids), the same semantics (``vh-current``) and the same work (parse + execute), with
the repeats alternating (peer, vheval, peer, vheval, ...) so drift on a shared machine hits both
alike. Measured: per program (each program's best of ``repeats``, median and total; batched, each
side running a block of programs back to back as a batch does, and interleaved program by
program, see :meth:`_Timings.run_block`), per step,
graph load (as ``vheval execute`` does it, and with every node's adjacency built, the state the
per-program timings run on) and the whole command (``vheval execute`` in a subprocess against a
plain loop over the peer with a 16-graph LRU cache, in a subprocess, on the same JSONL input in
a fixed shuffled order), with each command's peak RSS. Without the peer installed only vheval's
own times are reported and every ratio is None: no constant ever stands in for a measurement.
The result names the core that ran (``core``: ``compiled`` or ``pure``, see ``vheval._core``).
"""

from __future__ import annotations

import json
import random
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any

from vheval.env.batch import parse_graph_bytes
from vheval.env.executor import execute
from vheval.program.parser import clear_line_memo

__all__ = ["peer_loop", "run_benchmark"]


def _ms(t: float) -> float:
    return t * 1000.0


def _ratio(peer: float | None, ours: float) -> float | None:
    return None if peer is None or ours <= 0 else peer / ours


_HWM = ("import atexit, sys\n"
        "_HWM_FILE = sys.argv.pop(1)\n"
        "def _hwm():\n"
        "    with open('/proc/self/status') as fh, open(_HWM_FILE, 'w') as out:\n"
        "        out.write(next(l for l in fh if l.startswith('VmHWM')).split()[1])\n"
        "atexit.register(_hwm)\n")
"""Prefix of each timed child: at exit it writes its own peak RSS (VmHWM, KiB) to a file (the
parent's rusage would include the pre-exec image of a forked 80 MB parent)."""


def _child(code: str, args: list[str], tmp: Path) -> tuple[float, float | None, float]:
    """Run ``python -c code args``; (wall s, peak RSS MiB of that process or None, CPU s)."""
    hwm = tmp / "hwm.txt"
    hwm.unlink(missing_ok=True)
    has_proc = Path("/proc/self/status").is_file()
    argv = [sys.executable, "-c", (_HWM if has_proc else "") + code]
    argv += ([str(hwm)] if has_proc else []) + args
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=False)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    if proc.returncode != 0:
        err = proc.stderr.decode(errors="replace")
        raise RuntimeError(f"benchmark command exited {proc.returncode}: {err[-400:]}")
    rss = int(hwm.read_text()) / 1024.0 if has_proc and hwm.is_file() else None
    return wall, rss, cpu


def peer_loop(input_path: Path, output_path: Path, cache_size: int = 16) -> None:
    """The baseline command: read JSONL requests, run each with the peer (LRU graph cache)."""
    from vheval.bench.peer import load_peer

    peer = load_peer()
    cache: OrderedDict[str, Any] = OrderedDict()
    with input_path.open(encoding="utf-8") as fin, output_path.open("w") as fout:
        for line in fin:
            req = json.loads(line)
            g = cache.get(req["graph"])
            if g is None:
                with open(req["graph"], encoding="utf-8") as fh:
                    g = peer.load_graph(json.load(fh))
                cache[req["graph"]] = g
                if len(cache) > cache_size:
                    cache.popitem(last=False)
            else:
                cache.move_to_end(req["graph"])
            v = peer.run(req["program_text"], g)
            fout.write(json.dumps({"id": req["id"], "executable": v.executable,
                                   "first_failed_step": v.first_failed_step,
                                   "n_steps": v.n_steps, "error": v.error}) + "\n")


#: graph files per block of the in-process timing (each block: its programs' repeats, one side
#: at a time; bounds the graphs held in memory)
BLOCK_GRAPHS = 50


def run_benchmark(root: Path, *, repeats: int = 3, limit: int | None = None,
                  whole_command: bool = True) -> dict[str, Any]:
    """Measure vheval (and the peer, when installed) on the same records in one run.

    Args:
        root: data folder holding the verdict files and the program archive.
        repeats: timed runs per program per side (alternating); the best is kept.
        limit: only the first N graph files (their records), for quick runs.
        whole_command: also time the two whole commands on a JSONL of the records, twice each
            (2 x records lines) in a fixed shuffled order.
    """
    from vheval._core import core_status
    from vheval.bench.interpreter import iter_cases
    from vheval.bench.peer import load_peer, to_node_id_form
    from vheval.errors import ConfigError

    try:
        peer: Any = load_peer()
    except ConfigError:
        peer = None
    timings = _Timings()
    requests: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="vheval-bench-") as tmp:
        gdir = Path(tmp) / "graphs"
        gdir.mkdir()
        block: list[tuple[Any, Any, list[str]]] = []
        for n_case, case in enumerate(iter_cases(root, profiles=("vh-current",))):
            if limit is not None and n_case >= limit:
                break
            gpath = gdir / f"g{n_case}.json"
            gpath.write_bytes(case.raw)
            g, pg = timings.load(case.raw, gpath, peer)
            texts = [to_node_id_form(rec["program_text"]) for _, rec in case.records["vh-current"]]
            for text in texts:
                requests.append({"id": f"{n_case}:{len(requests)}", "program_text": text,
                                 "graph": str(gpath)})
            block.append((g, pg, texts))
            if len(block) == BLOCK_GRAPHS:
                timings.run_block(block, peer, repeats)
                block = []
        if block:
            timings.run_block(block, peer, repeats)
        out: dict[str, Any] = {
            "programs": len(timings.ours), "graphs": len(timings.ours_load),
            "steps": timings.n_steps, "repeats": repeats,
            "peer": "virtualhome-eval 0.1.1" if peer is not None else None,
            "semantics": "vh-current", "id_mode": "node",
            "core": core_status()["core"], "core_why": core_status()["why"],
        }
        out.update(timings.summary())
        if whole_command and requests:
            out.update(_whole_command(Path(tmp), requests, peer is not None))
    return out


class _Timings:
    """Per-program best times of both sides, two ways (see :meth:`run_block`), and graph loads."""

    def __init__(self) -> None:
        self.ours: list[float] = []
        self.theirs: list[float] = []
        self.ours_inter: list[float] = []
        self.theirs_inter: list[float] = []
        self.ours_load: list[float] = []
        self.ours_lazy: list[float] = []
        self.peer_load: list[float] = []
        self.n_steps = 0

    def load(self, raw: bytes, gpath: Path, peer: Any) -> tuple[Any, Any]:
        t0 = time.perf_counter()
        g = parse_graph_bytes(raw, gpath)  # what `vheval execute` does per graph file
        self.ours_lazy.append(_ms(time.perf_counter() - t0))
        g.index_all()  # ... plus every node's adjacency, which execute builds on first use
        self.ours_load.append(_ms(time.perf_counter() - t0))
        pg = None
        if peer is not None:
            t0 = time.perf_counter()
            pg = peer.load_graph(json.loads(raw)["init_graph"])
            self.peer_load.append(_ms(time.perf_counter() - t0))
        return g, pg

    def run_block(self, block: list[tuple[Any, Any, list[str]]], peer: Any, repeats: int
                  ) -> None:
        """Time every program of a block of graphs, best of ``repeats`` per side.

        Batched (the headline): each repeat runs the peer over the whole block, then vheval
        over it, as each runs a batch (its own caches warm; vheval's parser line memo emptied
        before each of its passes, so the parse is timed as a batch meets it). Interleaved:
        peer then vheval on each program in turn, so vheval's run always starts on caches the
        peer's ~3 ms run has just flushed (the measure of earlier versions; memo emptied
        before every vheval run)."""
        progs = [(g, pg, t) for g, pg, texts in block for t in texts]
        best_ours = [float("inf")] * len(progs)
        best_peer = [float("inf")] * len(progs)
        inter_ours = [float("inf")] * len(progs)
        inter_peer = [float("inf")] * len(progs)
        steps = [1] * len(progs)
        for _ in range(repeats):
            if peer is not None:
                for i, (_, pg, text) in enumerate(progs):
                    t = time.perf_counter()
                    peer.run(text, pg)
                    best_peer[i] = min(best_peer[i], time.perf_counter() - t)
            clear_line_memo()
            for i, (g, _, text) in enumerate(progs):
                t = time.perf_counter()
                res = execute(text, g, semantics="vh-current", id_mode="node")
                best_ours[i] = min(best_ours[i], time.perf_counter() - t)
                steps[i] = max(1, len(res.steps))
        for i, (g, pg, text) in enumerate(progs):
            for _ in range(repeats):
                if peer is not None:
                    t = time.perf_counter()
                    peer.run(text, pg)
                    inter_peer[i] = min(inter_peer[i], time.perf_counter() - t)
                clear_line_memo()
                t = time.perf_counter()
                execute(text, g, semantics="vh-current", id_mode="node")
                inter_ours[i] = min(inter_ours[i], time.perf_counter() - t)
        self.ours += map(_ms, best_ours)
        self.ours_inter += map(_ms, inter_ours)
        if peer is not None:
            self.theirs += map(_ms, best_peer)
            self.theirs_inter += map(_ms, inter_peer)
        self.n_steps += sum(steps)

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        n_steps = self.n_steps

        def side(name: str, per: list[float], load: list[float]) -> None:
            out[f"{name}_median_ms_per_program"] = statistics.median(per) if per else None
            out[f"{name}_total_ms"] = sum(per) if per else None
            out[f"{name}_ms_per_step"] = sum(per) / n_steps if per and n_steps else None
            out[f"{name}_median_graph_load_ms"] = statistics.median(load) if load else None

        side("vheval", self.ours, self.ours_load)
        side("peer", self.theirs, self.peer_load)
        out["vheval_median_graph_load_lazy_ms"] = (statistics.median(self.ours_lazy)
                                                   if self.ours_lazy else None)
        for key in ("median_ms_per_program", "total_ms", "ms_per_step", "median_graph_load_ms"):
            out[f"ratio_{key}"] = _ratio(out[f"peer_{key}"], out[f"vheval_{key}"] or 0.0)
        for name, per in (("vheval", self.ours_inter), ("peer", self.theirs_inter)):
            out[f"{name}_median_ms_per_program_interleaved"] = (statistics.median(per) if per
                                                                else None)
        out["ratio_median_ms_per_program_interleaved"] = _ratio(
            out["peer_median_ms_per_program_interleaved"],
            out["vheval_median_ms_per_program_interleaved"] or 0.0)
        return out


#: worker processes of the second vheval whole-command variant (the CI machine has 2 cores)
COMMAND_JOBS = 2


def _whole_command(tmp: Path, requests: list[dict[str, Any]], with_peer: bool
                   ) -> dict[str, Any]:
    lines = requests + requests
    random.Random(0).shuffle(lines)
    inp = tmp / "requests.jsonl"
    inp.write_text("".join(json.dumps(r) + "\n" for r in lines), encoding="utf-8")
    ours_code = "import sys; from vheval_cli.app import main; main()"
    ours_args = ["execute", "--input", str(inp), "--output", str(tmp / "ours.jsonl"),
                 "--semantics", "vh-current", "--id-mode", "node"]
    peer_code = ("import sys; from pathlib import Path; "
                 "from vheval.bench.interpreter_speed import peer_loop; "
                 "peer_loop(Path(sys.argv[1]), Path(sys.argv[2]))")
    peer_args = [str(inp), str(tmp / "peer.jsonl")]
    jobs_args = ours_args[:4] + [str(tmp / "ours_jobs.jsonl")] + ours_args[5:] + \
        ["--jobs", str(COMMAND_JOBS)]
    out: dict[str, Any] = {"command_lines": len(lines), "command_jobs": COMMAND_JOBS}
    ours: list[tuple[float, float | None, float]] = []
    theirs: list[tuple[float, float | None, float]] = []
    ours_jobs: list[tuple[float, float | None, float]] = []
    for _ in range(2):  # alternate vheval, peer, vheval --jobs N; keep each side's best wall time
        ours.append(_child(ours_code, ours_args, tmp))
        if with_peer:
            theirs.append(_child(peer_code, peer_args, tmp))
        ours_jobs.append(_child(ours_code, jobs_args, tmp))
    out["vheval_command_s"] = min(w for w, _, _ in ours)
    out["vheval_command_cpu_s"] = min(c for _, _, c in ours)
    out["vheval_command_peak_rss_mib"] = _max_rss(ours)
    out["peer_command_s"] = min(w for w, _, _ in theirs) if theirs else None
    out["peer_command_cpu_s"] = min(c for _, _, c in theirs) if theirs else None
    out["peer_command_peak_rss_mib"] = _max_rss(theirs)
    out["ratio_command"] = _ratio(out["peer_command_s"], out["vheval_command_s"])
    # CPU of a multi-process command is its children's; wall time is what a user waits for
    out["vheval_jobs_command_s"] = min(w for w, _, _ in ours_jobs)
    out["ratio_jobs_command"] = _ratio(out["peer_command_s"], out["vheval_jobs_command_s"])
    if (tmp / "ours_jobs.jsonl").read_bytes() != (tmp / "ours.jsonl").read_bytes():
        raise RuntimeError("vheval execute --jobs gave other output than one process")
    out["ratio_command_cpu"] = _ratio(out["peer_command_cpu_s"], out["vheval_command_cpu_s"])
    if with_peer:
        agree = _agreement(tmp / "ours.jsonl", tmp / "peer.jsonl")
        out["command_verdicts_agree"] = agree
    return out


def _max_rss(runs: list[tuple[float, float | None, float]]) -> float | None:
    vals = [r for _, r, _ in runs if r is not None]
    return max(vals) if vals else None


def _agreement(ours: Path, peer: Path) -> float:
    """Fraction of command output lines whose (executable, first_failed_step) agree, by id."""
    mine = {r["id"]: (r["executable"], r["first_failed_step"])
            for r in map(json.loads, ours.read_text().splitlines())}
    theirs = [json.loads(x) for x in peer.read_text().splitlines()]
    hits = sum(mine.get(r["id"]) == (r["executable"], r["first_failed_step"]) for r in theirs)
    return hits / max(1, len(theirs))

"""What the ``alns`` solver buys, written to ``reports/alns.md``.

Run from the repository root::

    python benchmarks/alns.py -o reports/alns.md --overwrite [--cache FILE] [--parts ...]

Parts (``--parts``, all by default):

``small``
    The small suite (``instances/small/``) against the certified optima of
    ``instances/small/optima.json`` (read when the part runs), seeds 0, 1 and 2 at the default
    budget; ``pdv`` and ``decoupled-a`` beside it.
``full``, ``cones``
    suite45 in the Table 1 setting (full visibility, 2–5 UAVs) and the Table 2 setting (every
    instance under the default cones, 1–4 UAVs): ``pdv``, ``decoupled-a`` and ``alns`` (seed 0,
    default budget), means per UAV count and every case.
``milp``
    ``milp`` with a 60 s limit (``--milp-seconds``) on the Table 1 cases: where it proves an
    optimum, is ``alns`` there?
``bounds``
    ``milp`` again with a longer limit (``--bound-seconds``, 300 s) on the cases of the
    ``milp`` part with 2 UAVs (``--bound-uavs``) it did not prove: a tighter lower bound, or
    a proof.  The report sums the best lower bound of every case of a UAV count into a bound on
    the mean optimum: no plan on this model can be shorter on the means than that, whatever
    the solver.
``real``
    The real DEM ``instances/real/jacksboro.json`` from a cold start (model built, not timed;
    an empty distance cache for each solver): ``pdv``, ``decoupled-a`` and ``alns`` with a
    120 s limit on the whole solve (``--real-seconds``); ``alns`` at its default budget (three
    starts of 2,000 iterations; ``--real-iterations`` sets the iterations per start), which ends
    within the limit here, so that its plan does not depend on the machine.

Every plan is verified with ``tcover verify``'s rules (:func:`tcover.verify.verify_solution`)
and the report counts only verified lengths.  Runs are in one process, one after the other;
lengths and iteration counts do not depend on the machine (iteration budgets, not the clock),
runtimes do.  With ``--cache FILE`` every finished run is appended to a JSON-lines file and a
rerun skips it, so an interrupted benchmark resumes.  ``--workers N`` runs the ``milp`` and
``bounds`` parts N at a time, each in its own process (their runtimes then share the cores).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from tcover.formats.files import write_text_atomic
from tcover.formats.instance import read_instance
from tcover.harness.bench import with_cones
from tcover.harness.optima import optimum_of, read_optima
from tcover.model.distances import DistanceOracle
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution

ROOT = Path(__file__).resolve().parent.parent
SMALL = ROOT / "instances" / "small"
SUITE = ROOT / "instances" / "suite45"
REAL = ROOT / "instances" / "real" / "jacksboro.json"
PARTS = ("small", "full", "cones", "milp", "bounds", "real")
BASELINES = ("pdv", "decoupled-a")


def _key(row: dict) -> str:
    return json.dumps([row["part"], row["instance"], row["uavs"], row["solver"], row["seed"]])


class Store:
    """The rows so far, and the cache file they are appended to."""

    def __init__(self, path: str | None):
        self.path = Path(path) if path else None
        self.rows: dict[str, dict] = {}
        if self.path is not None and self.path.exists():
            for line in self.path.read_text().splitlines():
                if line.strip():
                    row = json.loads(line)
                    self.rows[_key(row)] = row

    def get(self, part, instance, uavs, solver, seed=0):
        return self.rows.get(_key({"part": part, "instance": instance, "uavs": uavs,
                                   "solver": solver, "seed": seed}))

    def add(self, row: dict) -> None:
        self.rows[_key(row)] = row
        if self.path is not None:
            with open(self.path, "a") as handle:
                handle.write(json.dumps(row) + "\n")

    def part(self, name: str) -> list[dict]:
        return [r for r in self.rows.values() if r["part"] == name]


def import_bench(store: Store, part: str, folder: Path) -> int:
    """Take a part's rows from a ``tcover bench`` folder (``results.jsonl``: verified by the
    bench) instead of running them again: the Table 2 bench already ran ``pdv``,
    ``decoupled-a`` and ``alns`` (seed 0, ``alns`` at its defaults) on every cones case.  Bench
    rows carry no search statistics, so iterations per second and the time to 1% are not
    known for them.  Returns the rows taken."""
    taken = 0
    for line in (folder / "results.jsonl").read_text().splitlines():
        row = json.loads(line)
        if row.get("solver") not in (*BASELINES, "alns") or row.get("seed") != 0:
            continue
        store.rows[_key({"part": part, **row})] = {
            "part": part, "instance": row["instance"], "uavs": row["uavs"],
            "solver": row["solver"], "seed": 0, "status": row["status"],
            "verified": bool(row["verified"]), "length": row["length"],
            "seen": row["seen"], "coverable": row["coverable"],
            "runtime_s": row["runtime_s"], "viewpoints": row["viewpoints"],
            "params": row.get("params"), "from": str(folder)}
        taken += 1
    return taken


def first_within(stats: dict, share: float = 0.01) -> float | None:
    """Seconds from the start of the solve until the best plan was within ``share`` of the
    final length (the trajectory's first such point)."""
    traj, secs = stats.get("trajectory"), stats.get("trajectory_seconds")
    if not traj or not secs:
        return None
    final = traj[-1][1]
    for (_, length), s in zip(traj, secs, strict=True):
        if length <= final * (1 + share):
            return float(s)
    return None


def run_one(store: Store, part: str, name: str, problem, instance, uavs: int, solver: str,
            seed: int = 0, time_limit: float | None = None, params=None, progress=None) -> dict:
    row = store.get(part, name, uavs, solver, seed)
    if row is not None:
        return row
    if progress:
        progress(f"{part}: {name} {uavs} UAVs {solver} seed {seed}")
    start = time.perf_counter()
    solution = solve(problem, solver, uavs=uavs, seed=seed, time_limit=time_limit,
                     params=params or {})
    wall = time.perf_counter() - start
    report = verify_solution(instance, solution, problem, uavs=uavs)
    stats = solution.statistics
    row = {"part": part, "instance": name, "uavs": uavs, "solver": solver, "seed": seed,
           "status": solution.status, "verified": bool(report.complete),
           "length": report.total_length if report.complete else None,
           "seen": report.seen, "coverable": report.coverable,
           "runtime_s": solution.runtime_s, "wall_s": wall,
           "viewpoints": solution.viewpoint_count, "lower_bound": solution.lower_bound,
           "time_limit": time_limit}
    if solver == "alns":
        row |= {"iterations": stats.get("iterations"), "stopped_by": stats.get("stopped_by"),
                "starts": len(stats.get("starts") or [None]),
                "search_seconds": stats.get("search_seconds"),
                "init_seconds": stats.get("init_seconds"), "init": stats.get("init"),
                "init_lengths": stats.get("init_lengths"),
                "init_polished_length": stats.get("init_polished_length"),
                "to_1pct_s": first_within(stats), "last_best_iteration":
                    (stats.get("trajectory") or [[0]])[-1][0],
                "distance_rows": stats.get("distance_rows"),
                "improvements": {k: {n: v["best"] + v["better"] for n, v in table.items()}
                                 for k, table in stats.get("operators", {}).items()
                                 if k in ("destroy", "repair")}}
    store.add(row)
    return row


# --------------------------------------------------------------------------------------------
# The parts


def run_small(store, progress):
    optima = read_optima(SMALL / "optima.json")
    for path in sorted(SMALL.glob("small-*.json")):
        instance = read_instance(path)
        problem = build_problem(instance)
        for solver in BASELINES:
            run_one(store, "small", path.stem, problem, instance, instance.uavs, solver,
                    progress=progress)
        for seed in (0, 1, 2):
            row = run_one(store, "small", path.stem, problem, instance, instance.uavs, "alns",
                          seed, progress=progress)
            record = optima.get(path.stem)
            row["optimum"] = None if record is None or record.get("sha256") != instance.sha256 \
                else optimum_of(record)


def suite_paths():
    return sorted(SUITE.glob("s45-*.json"))


def run_suite(store, part, progress):
    counts = (2, 3, 4, 5) if part == "full" else (1, 2, 3, 4)
    for path in suite_paths():
        instance = read_instance(path)
        if part == "cones":
            instance = with_cones(instance)
        problem = build_problem(instance)
        for m in counts:
            for solver in (*BASELINES, "alns"):
                run_one(store, part, path.stem, problem, instance, m, solver, progress=progress)


@functools.lru_cache(maxsize=2)
def _built(path: str):
    instance = read_instance(path)
    return instance, build_problem(instance)


def _milp_row(part: str, path: str, uavs: int, seconds: float) -> dict:
    """One ``milp`` run in a worker process: the row, for the parent's store."""
    instance, problem = _built(path)
    return run_one(Store(None), part, Path(path).stem, problem, instance, uavs, "milp",
                   time_limit=seconds)


def run_milp_cases(store, part, cases, seconds, workers, progress):
    """``milp`` on ``cases`` (``(path, uavs)``), ``workers`` at a time."""
    todo = [(p, m) for p, m in cases if store.get(part, p.stem, m, "milp") is None]
    if workers <= 1:
        for path, m in todo:
            progress(f"{part}: {path.stem} {m} UAVs milp ({seconds:g} s)")
            store.add(_milp_row(part, str(path), m, seconds))
        return
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        runs = [pool.submit(_milp_row, part, str(p), m, seconds) for p, m in todo]
        for k, run in enumerate(runs):
            row = run.result()
            store.add(row)
            progress(f"{part}: {k + 1}/{len(runs)} {row['instance']} {row['uavs']} UAVs "
                     f"{row['status']} ({row['runtime_s']:.0f} s)")


def run_milp(store, seconds, progress, counts=(2, 3, 4, 5), workers=1):
    cases = [(p, m) for p in suite_paths() for m in counts]
    run_milp_cases(store, "milp", cases, seconds, workers, progress)


def run_bounds(store, seconds, progress, counts=(2,), workers=1):
    """The ``milp`` part's unproven cases with ``counts`` UAVs again, with ``seconds``."""
    cases = [(SUITE / f"{r['instance']}.json", r["uavs"]) for r in store.part("milp")
             if r["status"] != "optimal" and r["uavs"] in counts]
    run_milp_cases(store, "bounds", sorted(cases), seconds, workers, progress)


def run_real(store, seconds, iterations, progress):
    instance = read_instance(REAL)
    problem = build_problem(instance)
    for solver in (*BASELINES, "alns"):
        if store.get("real", REAL.stem, instance.uavs, solver, 0) is None:
            problem.distances = DistanceOracle(problem.graph, problem.candidates.graph_node)
        params = {"iterations": iterations} if solver == "alns" and iterations else {}
        run_one(store, "real", REAL.stem, problem, instance, instance.uavs, solver,
                time_limit=seconds, params=params, progress=progress)


# --------------------------------------------------------------------------------------------
# The report


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _shorter(a: float, b: float) -> str:
    """How much shorter ``a`` is than ``b`` (``—`` when ``b`` is zero: nothing to shorten)."""
    if b <= 0:
        return "—" if a > 0 else "0.0%"
    return _pct(1 - a / b)


def _mean(values) -> float:
    values = list(values)
    return statistics.mean(values) if values else math.nan


def _table(head: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(head) + " |",
           "|" + "|".join("---" if i == 0 else "---:" for i in range(len(head))) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out


def report_small(store) -> list[str]:
    rows = store.part("small")
    if not rows:
        return []
    optima = read_optima(SMALL / "optima.json")
    by = {(r["instance"], r["solver"], r["seed"]): r for r in rows}
    names = sorted({r["instance"] for r in rows})
    table, hits, times, gaps = [], 0, [], []
    for name in names:
        instance = read_instance(SMALL / f"{name}.json")
        record = optima.get(name)
        opt = optimum_of(record) if record and record.get("sha256") == instance.sha256 else None
        cells = [name, f"{opt:.2f}" if opt else "—"]
        for solver in BASELINES:
            r = by.get((name, solver, 0))
            cells.append(f"{(r['length'] - opt) / opt * 100:.2f}%" if r and opt and r["verified"]
                         else "—")
        for seed in (0, 1, 2):
            r = by.get((name, "alns", seed))
            if r is None or not r["verified"] or opt is None:
                cells.append("—")
                continue
            gap = (r["length"] - opt) / opt
            gaps.append(gap)
            hits += gap <= 1e-4
            times.append(r["runtime_s"])
            cells.append(f"{gap * 100:.3f}% ({r['runtime_s']:.2f} s)")
        table.append(cells)
    runs = len(gaps)
    return ["## Small suite: against the certified optima", "",
            "Gap `(length - optimum) / optimum` against `instances/small/optima.json`; `alns` at "
            "its default budget for seeds 0, 1, 2 (runtime: the solver's seconds, the model "
            "build excluded).", "",
            *_table(["instance", "optimum m", "pdv", "decoupled-a", "alns seed 0", "alns seed 1",
                     "alns seed 2"], table), "",
            f"**{hits} of {runs}** `alns` runs at the optimum (gap ≤ 0.01%); mean gap "
            f"{_pct(_mean(gaps)) if gaps else '—'}, largest {_pct(max(gaps)) if gaps else '—'}; "
            f"runtime mean {_mean(times):.2f} s, largest {max(times, default=math.nan):.2f} s.",
            ""]


def _suite_cases(store, part):
    rows = store.part(part)
    by = {(r["instance"], r["uavs"], r["solver"]): r for r in rows}
    cases = sorted({(r["instance"], r["uavs"]) for r in rows})
    out = []
    for name, m in cases:
        got = [by.get((name, m, s)) for s in (*BASELINES, "alns")]
        if all(g is not None and g["verified"] for g in got):
            out.append((name, m, *got))
    return out


def report_suite(store, part) -> list[str]:
    cases = _suite_cases(store, part)
    if not cases:
        return []
    title = ("## suite45, full visibility (Table 1 setting)" if part == "full" else
             "## suite45, viewing cones (Table 2 setting)")
    counts = sorted({m for _, m, *_ in cases})
    summary = []
    for m in counts:
        sel = [c for c in cases if c[1] == m]
        p = _mean(c[2]["length"] for c in sel)
        d = _mean(c[3]["length"] for c in sel)
        a = _mean(c[4]["length"] for c in sel)
        longer = sum(c[4]["length"] > min(c[2]["length"], c[3]["length"]) + 1e-6 for c in sel)
        rates = [c[4]["iterations"] / c[4]["search_seconds"] for c in sel
                 if c[4].get("search_seconds")]
        its = f"{_mean(rates):.0f}" if rates else "—"
        t1 = [c[4]["to_1pct_s"] for c in sel if c[4].get("to_1pct_s") is not None]
        summary.append([m, len(sel), f"{p:.1f}", f"{d:.1f}", f"{a:.1f}", _shorter(a, p),
                        _shorter(a, d), longer, f"{_mean(c[4]['viewpoints'] for c in sel):.1f}",
                        f"{_mean(c[2]['viewpoints'] for c in sel):.1f}",
                        f"{_mean(c[4]['runtime_s'] for c in sel):.2f}", its,
                        f"{_mean(t1):.2f}" if t1 else "—"])
    detail = []
    for name, m, p, d, a in cases:
        detail.append([name, m, f"{p['length']:.1f}", f"{d['length']:.1f}",
                       f"{a['length']:.1f}", _shorter(a["length"], p["length"]),
                       _shorter(a["length"], d["length"]), a.get("init", "—"),
                       a.get("last_best_iteration", "—"), f"{a['runtime_s']:.2f}"])
    source = next((c[4]["from"] for c in cases if c[4].get("from")), None)
    if source is not None:
        title += (f"\n\nThese rows are `{source}/results.jsonl`'s (the Table 2 bench, verified "
                  "there; `decoupled-a` with `max_seconds=30`), not run again; bench rows keep "
                  "no search statistics, hence no *it/s* or *to 1%*.")
    return [title, "", "Mean verified length per UAV count (paired: every case where all "
            "three verified); *shorter* compares the means; *longer* counts the cases where "
            "`alns` is longer than the better of `pdv` and `decoupled-a`; *it/s* is search "
            "iterations per second; *to 1%* the seconds from the start of the solve until the "
            "best plan was within 1% of the final length; *last new best* counts the "
            "iterations of the starts one after the other (each start has the whole budget).",
            "",
            *_table(["UAVs", "cases", "pdv m", "decoupled-a m", "alns m", "shorter than pdv",
                     "shorter than decoupled-a", "longer", "alns viewpoints",
                     "pdv viewpoints", "alns s", "it/s", "to 1% s"], summary), "",
            "<details><summary>Every case</summary>", "",
            *_table(["instance", "UAVs", "pdv m", "decoupled-a m", "alns m", "vs pdv",
                     "vs decoupled-a", "start", "last new best (iteration)", "alns s"], detail),
            "", "</details>", ""]


def report_milp(store) -> list[str]:
    rows = store.part("milp")
    if not rows:
        return []
    alns = {(r["instance"], r["uavs"]): r for r in store.part("full") if r["solver"] == "alns"}
    proven = [r for r in rows if r["status"] == "optimal" and r["verified"]]
    table, equal = [], 0
    for r in sorted(proven, key=lambda r: (r["instance"], r["uavs"])):
        a = alns.get((r["instance"], r["uavs"]))
        if a is None or not a["verified"]:
            continue
        same = a["length"] <= r["length"] * (1 + 1e-6) + 1e-6
        equal += same
        table.append([r["instance"], r["uavs"], f"{r['length']:.2f}", f"{a['length']:.2f}",
                      "yes" if same else f"no (+{_pct(a['length'] / r['length'] - 1)})",
                      f"{r['runtime_s']:.1f}"])
    return ["## Against `milp`'s proven optima (Table 1 cases)", "",
            f"`milp` with a {rows[0].get('time_limit', 60) or 60:g} s limit on the "
            f"{len(rows)} Table 1 cases proved {len(proven)} optimal; `alns` equals the "
            f"optimum on **{equal} of {len(table)}**.", "",
            *_table(["instance", "UAVs", "optimum m", "alns m", "equal", "milp s"], table), ""]


def best_bounds(store, m: int) -> dict[str, tuple[float, bool]]:
    """Per Table 1 case with ``m`` UAVs: the best lower bound ``milp`` reached (the ``milp``
    and ``bounds`` parts) and whether it is a proven optimum."""
    out: dict[str, tuple[float, bool]] = {}
    for r in store.part("milp") + store.part("bounds"):
        if r["uavs"] != m or not r["verified"]:
            continue
        proven = r["status"] == "optimal"
        bound = r["length"] if proven else (r.get("lower_bound") or 0.0)
        old = out.get(r["instance"], (0.0, False))
        out[r["instance"]] = (max(old[0], bound), old[1] or proven)
    return out


def report_bounds(store) -> list[str]:
    rows = store.part("bounds")
    if not rows:
        return []
    seconds = rows[0].get("time_limit")
    by = {(r["instance"], r["uavs"], r["solver"]): r for r in store.part("full")}
    lines = ["## How short can a plan be? `milp`'s lower bounds", "",
             f"`milp` again with a {seconds:g} s limit on the cases the `milp` part did not "
             "prove.  A case's *bound* is the best lower bound of either run (the optimum where "
             "one is proven); summed over every case of a UAV count it bounds the mean optimum: "
             "no plan on this model, by any solver, is shorter on the means.", ""]
    for m in sorted({r["uavs"] for r in rows}):
        bounds = best_bounds(store, m)
        names = sorted(n for n in bounds
                       if all(by.get((n, m, s), {}).get("verified") for s in (*BASELINES, "alns")))
        length = {s: [by[(n, m, s)]["length"] for n in names] for s in (*BASELINES, "alns")}
        lower = [bounds[n][0] for n in names]
        milp_best = {r["instance"]: r for r in rows if r["uavs"] == m}
        table, shorter_found = [], 0
        for k, n in enumerate(names):
            r = milp_best.get(n)
            if r is None:
                continue
            a = length["alns"][k]
            shorter_found += r["verified"] and r["length"] < a - 1e-6
            table.append([n, f"{length['pdv'][k]:.1f}", f"{length['decoupled-a'][k]:.1f}",
                          f"{a:.1f}", f"{r['length']:.1f}" if r["verified"] else "failed",
                          f"{lower[k]:.1f}", _pct(1 - lower[k] / a) if a > 0 else "—",
                          r["status"], f"{r['runtime_s']:.0f}"])
        proven = sum(bounds[n][1] for n in names)
        mean_lb, mean_p = _mean(lower), _mean(length["pdv"])
        mean_d, mean_a = _mean(length["decoupled-a"]), _mean(length["alns"])
        lines += [f"### {m} UAVs", "",
                  *_table(["instance", "pdv m", "decoupled-a m", "alns m", "milp m",
                           "bound m", "alns above bound", "milp status", "milp s"], table), "",
                  f"Over the {len(names)} cases ({proven} proven optimal): mean bound "
                  f"**{mean_lb:.1f} m** against `pdv` {mean_p:.1f}, `decoupled-a` {mean_d:.1f} "
                  f"and `alns` {mean_a:.1f}.  The mean optimum is therefore at most "
                  f"**{_shorter(mean_lb, mean_p)}** shorter than `pdv`'s mean and at most "
                  f"**{_shorter(mean_lb, mean_d)}** shorter than `decoupled-a`'s; `alns` is "
                  f"{_shorter(mean_a, mean_p)} and {_shorter(mean_a, mean_d)} shorter, within "
                  f"{_pct(mean_a / mean_lb - 1)} of the bound.  `milp` found a plan shorter than "
                  f"`alns`'s on {shorter_found} of these cases.", ""]
    return lines


def report_real(store) -> list[str]:
    rows = {r["solver"]: r for r in store.part("real")}
    if "alns" not in rows:
        return []
    a = rows["alns"]
    lines = ["## Real DEM: Jacksboro, from a cold start", "",
             "`instances/real/jacksboro.json` (3 UAVs): the model built once (not timed), an "
             "empty distance cache for each solver, and a limit on the whole solve; *wall* is "
             "the `solve()` call, geometry included.", ""]
    table = []
    for s in (*BASELINES, "alns"):
        r = rows.get(s)
        if r is None:
            continue
        table.append([s, f"{r['length'] / 1000:.2f}" if r["verified"] else "failed",
                      r["viewpoints"], r["status"], f"{r['wall_s']:.1f}"])
    lines += _table(["solver", "length km", "viewpoints", "status", "wall s"], table)
    if "pdv" in rows and a["verified"]:
        lines += ["", f"`alns` is **{_shorter(a['length'], rows['pdv']['length'])}** shorter "
                  f"than `pdv` and {_shorter(a['length'], rows['decoupled-a']['length'])} "
                  f"shorter than `decoupled-a`; {a['iterations']} iterations in "
                  f"{a.get('starts', 1)} starts "
                  f"({a['iterations'] / a['search_seconds']:.1f} per second) after "
                  f"{a['init_seconds']:.1f} s of initial plans (start: {a['init']}), "
                  f"{a['distance_rows']} distance rows; within 1% of its final length after "
                  f"{a['to_1pct_s']:.1f} s."]
    return lines + [""]


def format_report(store, command: str) -> str:
    lines = ["# `alns`: adaptive large neighbourhood search against the paper's methods", "",
             f"Written by `{command}` on this 2-core machine (shared: runtimes are noisy; "
             "lengths and iterations are not — budgets are iterations, the clock only a cap). "
             "Every length is verified by `tcover verify`'s rules.", ""]
    lines += report_small(store)
    lines += report_suite(store, "full")
    lines += report_milp(store)
    lines += report_bounds(store)
    lines += report_suite(store, "cones")
    lines += report_real(store)
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default="reports/alns.md")
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--cache", help="JSON-lines file of finished runs (resumes)")
    parser.add_argument("--parts", default=",".join(PARTS))
    parser.add_argument("--milp-seconds", type=float, default=60.0)
    parser.add_argument("--milp-uavs", default="2,3,4,5", help="UAV counts of the milp part")
    parser.add_argument("--bound-seconds", type=float, default=300.0,
                        help="milp's limit in the bounds part")
    parser.add_argument("--bound-uavs", default="2", help="UAV counts of the bounds part")
    parser.add_argument("--workers", type=int, default=1,
                        help="milp and bounds runs at a time (processes)")
    parser.add_argument("--real-seconds", type=float, default=120.0)
    parser.add_argument("--real-iterations", type=int, default=None,
                        help="alns's iterations per start on the real DEM (default: its own)")
    parser.add_argument("--cones-from", default=None, metavar="FOLDER",
                        help="take the cones part from this tcover bench folder "
                             "(reports/table2) instead of running it")
    parser.add_argument("--report-only", action="store_true",
                        help="write the report from the cache without running anything")
    args = parser.parse_args(argv)
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    for p in parts:
        if p not in PARTS:
            parser.error(f"unknown part {p!r} (parts: {', '.join(PARTS)})")
    store = Store(args.cache)

    def progress(text):
        print(f"alns bench: {text}", file=sys.stderr, flush=True)

    if args.cones_from:
        taken = import_bench(store, "cones", Path(args.cones_from))
        progress(f"cones: {taken} rows from {args.cones_from}/results.jsonl")
        parts = [p for p in parts if p != "cones"]
    if not args.report_only:
        for p in parts:
            if p == "small":
                run_small(store, progress)
            elif p in ("full", "cones"):
                run_suite(store, p, progress)
            elif p == "milp":
                run_milp(store, args.milp_seconds, progress,
                         tuple(int(m) for m in args.milp_uavs.split(",")), args.workers)
            elif p == "bounds":
                run_bounds(store, args.bound_seconds, progress,
                           tuple(int(m) for m in args.bound_uavs.split(",")), args.workers)
            else:
                run_real(store, args.real_seconds, args.real_iterations, progress)
    command = "python benchmarks/alns.py " + " ".join(argv if argv is not None else sys.argv[1:])
    write_text_atomic(args.output, format_report(store, command), overwrite=args.overwrite)
    progress(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Optimality gaps of solvers on a suite with certified optima (``tcover gaps``).

Every solution is verified; a solution that does not verify is reported as failed and never
counted.  The gap of a verified length ``L`` to the optimum ``L*`` is ``(L - L*) / L*``.  The
report (Markdown) lists, per instance and solver, the verified length, the gap and the runtime,
then the mean per solver; the record (JSON, ``tcover-gaps/1``) keeps the same numbers for the
regression tests.
"""

from __future__ import annotations

import json
import os
import statistics
from collections.abc import Callable, Sequence
from pathlib import Path

from tcover.errors import InputError
from tcover.formats.files import write_text_atomic
from tcover.formats.instance import read_instance
from tcover.harness.bench import Task, run_task
from tcover.harness.optima import optimum_of, read_optima
from tcover.harness.suite import suite_instances

FORMAT = "tcover-gaps/1"


def run_gaps(folder: str | os.PathLike, optima: dict[str, dict], solvers: Sequence[str], *,
             time_limit: float | None = 60.0, seed: int = 0,
             progress: Callable[[str], None] | None = None) -> list[dict]:
    """One row per (instance, solver): verified length, gap, runtime, status (the runs are
    the bench's, :func:`tcover.harness.bench.run_task`)."""
    rows = []
    for path in suite_instances(folder):
        record = optima.get(path.stem)
        if record is None:
            raise InputError(str(path), "has no record in the optima file")
        instance = read_instance(path)
        if record.get("sha256") and record["sha256"] != instance.sha256:
            raise InputError(str(path), "changed since its optimum was certified (rerun "
                             "tcover optima)")
        optimum = optimum_of(record)
        if progress:
            progress(path.stem)
        task = Task(str(path.resolve()), path.stem, instance.sensor.cones is not None,
                    instance.uavs, tuple((name, {}, seed) for name in solvers), time_limit,
                    optimum)
        for run in run_task(task):
            length = run.get("length")
            gap = None
            if length is not None and optimum is not None and run["seen"] == run["coverable"]:
                gap = (length - optimum) / optimum if optimum > 0 else 0.0
            rows.append({"instance": path.stem, "solver": run["solver"],
                         "status": run["status"], "verified": run["verified"],
                         "length": length, "optimum": optimum, "gap": gap,
                         "lower_bound": run.get("lower_bound"),
                         "runtime_s": run.get("runtime_s")})
    return rows


def mean_gaps(rows: list[dict]) -> dict[str, dict]:
    """Per solver: mean and max gap over verified rows with an optimum, and failures."""
    out: dict[str, dict] = {}
    for name in dict.fromkeys(r["solver"] for r in rows):
        mine = [r for r in rows if r["solver"] == name]
        gaps = [r["gap"] for r in mine if r["gap"] is not None]
        out[name] = {"mean_gap": statistics.mean(gaps) if gaps else None,
                     "max_gap": max(gaps) if gaps else None, "runs": len(mine),
                     "failed": sum(not r["verified"] for r in mine),
                     "mean_runtime_s": statistics.mean(r["runtime_s"] for r in mine
                                                       if r["runtime_s"] is not None)
                     if any(r["runtime_s"] is not None for r in mine) else None}
    return out


def _pct(value) -> str:
    return "—" if value is None else f"{100 * value:.2f}%"


def format_report(rows: list[dict], command: str) -> str:
    """The Markdown gap report."""
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    by = {(r["instance"], r["solver"]): r for r in rows}
    lines = ["# Optimality gaps on the small suite", "",
             f"Written by `{command}`. Lengths are verified (metres); the gap is "
             "`(length - optimum) / optimum` against the certified optimum of "
             "`instances/small/optima.json`; runtimes are the solver's seconds (model build "
             "excluded). A solution that does not verify would show as *failed* and is never "
             "counted; one stopped by the time limit says so (its length depends on the "
             "machine's speed).", "",
             "| instance | optimum m | " + " | ".join(solvers) + " |",
             "|---|---:|" + "---:|" * len(solvers)]
    for name in dict.fromkeys(r["instance"] for r in rows):
        cells = []
        for s in solvers:
            r = by[(name, s)]
            if not r["verified"]:
                cells.append("failed")
            else:
                capped = ", stopped by the time limit" if r["status"] == "time_limit" else ""
                cells.append(f"{r['length']:.1f} ({_pct(r['gap'])}, {r['runtime_s']:.2f} s"
                             f"{capped})")
        optimum = by[(name, solvers[0])]["optimum"]
        lines.append(f"| {name} | {'—' if optimum is None else f'{optimum:.1f}'} | "
                     + " | ".join(cells) + " |")
    means = mean_gaps(rows)
    lines += ["", "| solver | mean gap | max gap | mean runtime s | failed |",
              "|---|---:|---:|---:|---:|"]
    for s in solvers:
        m = means[s]
        runtime = "—" if m["mean_runtime_s"] is None else f"{m['mean_runtime_s']:.3f}"
        lines.append(f"| {s} | {_pct(m['mean_gap'])} | {_pct(m['max_gap'])} | {runtime} | "
                     f"{m['failed']} |")
    return "\n".join(lines) + "\n"


def write_gaps(folder, optima_path, solvers, report_path, record_path=None, *,
               time_limit: float | None = 60.0, overwrite: bool = False, progress=None) -> list:
    """Run, then write the Markdown report and (optionally) the JSON record."""
    for path in (report_path, record_path):
        if path is not None and Path(path).exists() and not overwrite:
            raise InputError(str(path), "already exists (pass --overwrite to replace it)")
    rows = run_gaps(folder, read_optima(optima_path), solvers, time_limit=time_limit,
                    progress=progress)
    command = (f"tcover gaps {folder} --optima {optima_path} --solvers {','.join(solvers)} "
               f"-o {report_path}" + (f" --record {record_path}" if record_path else ""))
    write_text_atomic(report_path, format_report(rows, command), overwrite=overwrite)
    if record_path is not None:
        data = {"format": FORMAT, "command": command, "solvers": mean_gaps(rows), "rows": rows}
        write_text_atomic(record_path, json.dumps(data, indent=1) + "\n", overwrite=overwrite)
    return rows

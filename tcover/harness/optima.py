"""Certified optima of a suite (``tcover-optima/1``): ``tcover optima DIR -o DIR/optima.json``.

For each instance the ``milp`` solver runs under a time limit; its solution is verified by the
reference verifier.  An optimum is *certified* when the MILP proves optimality and the solution
verifies; ``cpsat`` runs beside it as an independent check (agreeing to 1e-6 where both prove
optimality, bracketing otherwise).  The file records, per instance, the optimum, the bounds, the
times and what CP-SAT found, and the command that made it.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

from tcover.errors import InputError
from tcover.formats.files import write_text_atomic
from tcover.formats.instance import read_instance, read_text
from tcover.harness.suite import suite_instances
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution

FORMAT = "tcover-optima/1"


def certify(path: Path, time_limit: float, cross_check: bool = True) -> dict:
    """Solve one instance exactly and return its record."""
    instance = read_instance(path)
    problem = build_problem(instance)
    start = time.perf_counter()
    milp = solve(problem, "milp", time_limit=time_limit)
    seconds = time.perf_counter() - start
    report = verify_solution(instance, milp, problem)
    stats = milp.statistics
    record = {
        "sha256": instance.sha256,
        "candidates": problem.candidates.count,
        "uavs": problem.uavs,
        "cones": instance.sensor.cones is not None,
        "starts": instance.starts is not None,
        "active_components": len(problem.coverage.active_components),
        "coverable": problem.coverage.n_coverable,
        "status": milp.status,
        "verified": report.valid,
        "certified": milp.status == "optimal" and report.valid,
        "optimum": report.total_length if milp.status == "optimal" and report.valid else None,
        "best_length": report.total_length,
        "lower_bound": milp.lower_bound,
        "root_bound": stats.get("root_bound"),
        "milp_seconds": round(seconds, 3),
        "milp": {k: stats[k] for k in ("viewpoints", "targets", "cut_rounds", "mip_solves",
                                        "cuts", "fixed_columns") if k in stats},
    }
    if record["optimum"] and record["root_bound"] is not None:
        record["root_gap"] = max(0.0, 1.0 - record["root_bound"] / record["optimum"])
    if cross_check:
        start = time.perf_counter()
        cp = solve(problem, "cpsat", time_limit=time_limit)
        cp_report = verify_solution(instance, cp, problem)
        record["cpsat"] = {"status": cp.status, "length": cp_report.total_length,
                           "verified": cp_report.valid, "lower_bound": cp.lower_bound,
                           "seconds": round(time.perf_counter() - start, 3)}
    return record


def write_optima(folder: str | os.PathLike, output: str | os.PathLike, *, time_limit: float,
                 cross_check: bool = True, overwrite: bool = False,
                 progress: Callable[[str], None] | None = None) -> dict:
    """Certify every instance of ``folder`` and write the optima file."""
    if Path(output).exists() and not overwrite:
        raise InputError(str(output), "already exists (pass --overwrite to replace it)")
    records = {}
    for path in suite_instances(folder):
        if progress:
            progress(path.stem)
        records[path.stem] = certify(path, time_limit, cross_check)
    data = {"format": FORMAT, "time_limit_s": time_limit,
            "command": f"tcover optima {folder} -o {output} --time-limit {time_limit:g}",
            "instances": records}
    write_text_atomic(output, json.dumps(data, indent=1) + "\n", overwrite=overwrite)
    return data


def read_optima(path: str | os.PathLike) -> dict[str, dict]:
    """The per-instance records of an optima file."""
    try:
        data = json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(str(path), f"is not a {FORMAT} file")
    return data["instances"]


def optimum_of(record: dict) -> float | None:
    """The certified optimum of a record, or ``None``."""
    value = record.get("optimum")
    return None if value is None or not math.isfinite(value) else float(value)

"""Benchmark runs over a suite of instances (``tcover bench``).

A *run* is one (instance, solver, parameter overrides, UAV count, seed, cone model) and gives
one row of ``results.jsonl``: the verified length and coverage, runtime, status, and the lower
bound and certified optimum where known.  A run whose solution does not verify is recorded with
``verified: false`` (and its first violations) and never counted by the report.

Runs that share an instance, cone model and UAV count form one *task*, so a worker builds each
model once.  Tasks go to local processes (``workers``) or to a Dask distributed cluster
(``scheduler``); the caller appends rows as runs finish, each line flushed and synced, so an
interrupted bench loses nothing already written, and rerunning it skips the finished runs (a
line cut short by the interruption is dropped).  Dask workers must see the suite folder at the
same path (a shared file system) and have tcover installed.

Erred runs.  A run that could not be made is a row with ``status: "error"`` and an ``error``
saying why: an exception, a refusal, or its worker process dying under it (SIGKILL — what the
out-of-memory killer sends — or a crash; :func:`run_local` notices the dead process, records
its run, starts a new worker and goes on with the task's other runs).  The next bench of the
same command runs erred runs again: the new row is appended after the old one and supersedes
it.  The rows that count are :func:`current_rows`, the last row of each run; ``tcover report``
reads only those, so a superseded erred row is neither counted nor listed as failed.

Digests.  Each row records ``sha256``, the digest of the instance file's text (as solutions
do), and ``data_sha256`` (:func:`data_digest`), which also covers the terrain file the instance
names; a bench refuses an instance whose digests differ from those its rows were made with.
Rows written before ``data_sha256`` existed have ``sha256`` only; for them a changed terrain
file cannot be noticed (those reports are to be regenerated).
"""

from __future__ import annotations

import collections
import dataclasses
import datetime
import hashlib
import itertools
import json
import multiprocessing
import os
import platform
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

from tcover.errors import InputError
from tcover.formats.files import write_text_atomic
from tcover.formats.instance import ConeSpec, Instance, read_instance
from tcover.harness.optima import optimum_of, read_optima
from tcover.harness.suite import suite_instances
from tcover.model.cluster import CONNECT_TIMEOUT, connect
from tcover.model.problem import Problem, build_problem
from tcover.registry import get_solver
from tcover.solve import solve
from tcover.verify import verify_solution

RESULTS = "results.jsonl"
CONFIG = "bench.json"
#: Fields that identify a run; a row with the same values is the same run.
KEY_FIELDS = ("instance", "solver", "params", "uavs", "seed", "cones")
#: Test hook: when this environment variable names a file, the first run that manages to create
#: it writes its worker's pid and run there and then sleeps (so a test can kill that worker).
HOLD_ENV = "TCOVER_TEST_HOLD_RUN"
#: Sidecar files a terrain loader may read beside the data file (the CRS of an ``.asc``,
#: world files and GDAL's ``.aux.xml`` metadata of a GeoTIFF); digested when present.
SIDECARS = (".prj", ".tfw", ".tifw", ".tiffw", ".wld")


def data_digest(instance: Instance) -> str:
    """``sha256`` over the instance file's text digest and the bytes of the terrain file it
    names (``.npy``, ``.npz``, ``.asc``, GeoTIFF) and of that file's sidecars: one digest per
    version of everything the model is built from.  For ``heights`` and ``generator`` terrains
    the instance text determines the terrain, and only its digest goes in."""
    digest = hashlib.sha256(b"tcover-data/1\n" + (instance.sha256 or "").encode() + b"\n")
    name = instance.terrain.file
    if name is not None:
        path = Path(name)
        if not path.is_absolute() and instance.base_dir is not None:
            path = instance.base_dir / path
        sidecars = {path.with_suffix(s) for s in SIDECARS} - {path}
        sidecars.add(path.with_name(path.name + ".aux.xml"))
        for part in [path] + sorted(sidecars):
            if part == path or part.is_file():
                with open(part, "rb") as handle:
                    digest.update(f"{part.name}\n".encode())
                    digest.update(hashlib.file_digest(handle, "sha256").digest())
    return digest.hexdigest()


@dataclasses.dataclass(frozen=True)
class Task:
    """The runs of one instance under one cone setting and UAV count.

    ``runs`` holds ``(solver, params, seed)`` with ``params`` the overrides as a mapping.
    ``optimum`` is the certified optimum when it applies (same UAVs, same cone model);
    ``family`` the terrain family of a generated terrain; ``sha256`` the instance file's digest
    (the worker records :func:`data_digest` of what it loaded in each row).
    """

    path: str
    instance: str
    cones: bool
    uavs: int
    runs: tuple[tuple[str, Mapping[str, Any], int], ...]
    time_limit: float | None
    optimum: float | None
    family: str | None = None
    sha256: str | None = None


def run_key(row: Mapping[str, Any]) -> str:
    """The identity of a run as a string (params key-sorted)."""
    return json.dumps([row[k] for k in KEY_FIELDS], sort_keys=True)


def current_rows(rows: Iterable[dict]) -> list[dict]:
    """The last row of each run, in the order of those last rows: a run retried after it erred
    has two rows, and the later one supersedes the earlier."""
    rows = list(rows)
    last = {run_key(r): i for i, r in enumerate(rows)}
    return [r for i, r in enumerate(rows) if last[run_key(r)] == i]


def param_grid(solver: str, grid: Mapping[str, Sequence[str]]) -> list[dict[str, Any]]:
    """Every combination of the grid's values for the parameters ``solver`` declares.

    Parameters a solver does not declare are left out for it, so ``--param alpha=...`` sweeps
    ``pdv`` while a baseline in the same bench runs once with its defaults.
    """
    declared = {p.name: p for p in get_solver(solver).parameters}
    names = [n for n in grid if n in declared]
    values = [[declared[n].parse(v) for v in grid[n]] for n in names]
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*values)]


def parse_param_grid(texts: Iterable[str], solvers: Sequence[str]) -> dict[str, list[str]]:
    """``name=v1,v2,...`` strings to a grid; each name must belong to one of the solvers."""
    grid: dict[str, list[str]] = {}
    declared = {p.name for s in solvers for p in get_solver(s).parameters}
    for text in texts:
        name, sep, values = text.partition("=")
        name = name.strip()
        if not sep or not name or not values.strip():
            raise InputError("param", f"expected name=v1,v2,..., got {text!r}")
        if name not in declared:
            raise InputError(f"param {name}", f"none of {', '.join(solvers)} has this parameter")
        if name in grid:
            raise InputError(f"param {name}", "given twice")
        grid[name] = [v.strip() for v in values.split(",") if v.strip()]
    for solver in solvers:
        param_grid(solver, grid)  # refuse bad values before any run starts
    return grid


def _optimum_for(record: dict | None, instance: Instance, uavs: int, cones: bool):
    """The certified optimum, if it is for this file, UAV count and cone model."""
    if record is None or uavs != instance.uavs or record.get("sha256") != instance.sha256:
        return None
    if cones != (instance.sensor.cones is not None):
        return None
    return optimum_of(record)


def plan_tasks(folder: str | os.PathLike, solvers: Sequence[str], *,
               uavs: Sequence[int] | None = None, grid: Mapping[str, Sequence[str]] = {},
               seeds: int = 1, cones: bool = False, time_limit: float | None = None,
               done: set[str] = frozenset(),
               recorded: Mapping[str, str] | None = None) -> list[Task]:
    """The tasks of a bench, leaving out the runs in ``done`` (keys from :func:`run_key`).

    ``recorded`` maps instance names to the digests their earlier rows were made with (sets of
    ``(sha256, data_sha256)``, ``data_sha256`` ``None`` in old rows); an instance file or
    terrain file that changed since is refused, so old and new runs never mix.

    ``uavs`` ``None`` uses each instance's own UAV count.  A run's ``cones`` is the model it
    uses: ``cones`` asks for it everywhere, and an instance with its own cones always uses them.
    The certified optima of ``folder/optima.json`` (if present) are attached where they apply.
    """
    optima_path = Path(folder) / "optima.json"
    optima = read_optima(optima_path) if optima_path.exists() else {}
    combos = [(s, p) for s in solvers for p in param_grid(s, grid)]
    tasks = []
    for path in suite_instances(folder):
        instance = read_instance(path)
        if recorded and path.stem in recorded:
            data = data_digest(instance)
            for text, whole in recorded[path.stem]:
                if text != instance.sha256 or (whole is not None and whole != data):
                    what = "" if text != instance.sha256 else \
                        f"its terrain file {instance.terrain.file!r} "
                    raise InputError(str(path), f"{what}changed since its runs in "
                                     "results.jsonl were made; bench into a new folder")
        uses_cones = cones or instance.sensor.cones is not None
        for m in (uavs or [instance.uavs]):
            runs = []
            for (solver, params), seed in itertools.product(combos, range(seeds)):
                key = run_key({"instance": path.stem, "solver": solver, "params": params,
                               "uavs": m, "seed": seed, "cones": uses_cones})
                if key not in done:
                    runs.append((solver, params, seed))
            if runs:
                optimum = _optimum_for(optima.get(path.stem), instance, m, uses_cones)
                family = instance.terrain.generator.family if instance.terrain.generator \
                    else None
                tasks.append(Task(str(path.resolve()), path.stem, uses_cones, m, tuple(runs),
                                  time_limit, optimum, family, instance.sha256))
    return tasks


def with_cones(instance: Instance) -> Instance:
    """The instance under the cone model (its own cones, or the defaults of paper §III.D)."""
    if instance.sensor.cones is not None:
        return instance
    sensor = dataclasses.replace(instance.sensor, cones=ConeSpec())
    return dataclasses.replace(instance, sensor=sensor)


#: The last model each worker thread built: consecutive tasks of one instance reuse it.
_last_model = threading.local()


def _model(path: str, cones: bool) -> tuple[Instance, Problem, str]:
    """The instance, its built model and :func:`data_digest` (the last ones if unchanged)."""
    instance = read_instance(path)
    digest = data_digest(instance)
    key = (path, digest, cones)
    if getattr(_last_model, "key", None) != key:
        if cones:
            instance = with_cones(instance)
        _last_model.key, _last_model.value = key, (instance, build_problem(instance), digest)
    return _last_model.value


def _one_run(instance: Instance, problem: Problem, task: Task, solver: str,
             params: Mapping[str, Any], seed: int, digest: str | None = None) -> dict:
    row: dict[str, Any] = {"instance": task.instance, "solver": solver, "params": dict(params),
                           "uavs": task.uavs, "seed": seed, "cones": task.cones,
                           "time_limit": task.time_limit, "optimum": task.optimum,
                           "family": task.family, "sha256": task.sha256,
                           "data_sha256": digest}
    try:
        solution = solve(problem, solver, uavs=task.uavs, params=params, seed=seed,
                         time_limit=task.time_limit)
        report = verify_solution(instance, solution, problem, uavs=task.uavs)
    except Exception as exc:  # noqa: BLE001 - one broken run must not stop a bench of hundreds
        why = str(exc) if isinstance(exc, InputError) else f"{type(exc).__name__}: {exc}"
        return row | {"status": "error", "verified": False, "error": why}
    row |= {"status": solution.status, "verified": report.valid,
            "length": report.total_length if report.valid else None,
            "seen": report.seen, "coverable": report.coverable,
            "runtime_s": round(solution.runtime_s, 4), "lower_bound": solution.lower_bound,
            "viewpoints": solution.viewpoint_count}
    if not report.valid:
        row["violations"] = [v.message for v in report.violations[:5]]
    return row


def _error_row(task: Task, solver: str, params: Mapping[str, Any], seed: int, why: str) -> dict:
    return {"instance": task.instance, "solver": solver, "params": dict(params),
            "uavs": task.uavs, "seed": seed, "cones": task.cones, "status": "error",
            "verified": False, "error": why, "time_limit": task.time_limit,
            "sha256": task.sha256, "host": socket.gethostname(),
            "finished": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")}


def _hold(task: Task, solver: str, seed: int) -> None:
    """The test hook of :data:`HOLD_ENV` (nothing happens unless it is set)."""
    path = os.environ.get(HOLD_ENV)
    if not path:
        return
    try:  # the lock file stays: only the first run to make it holds
        os.close(os.open(path + ".lock", os.O_WRONLY | os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        return
    with open(path + ".part", "w") as handle:
        json.dump({"pid": os.getpid(), "instance": task.instance, "solver": solver,
                   "uavs": task.uavs, "seed": seed}, handle)
    os.replace(path + ".part", path)
    time.sleep(600)


def iter_task(task: Task) -> Iterator[dict]:
    """Build the task's model (or reuse the last one) and do its runs, one row per run as it
    finishes."""
    try:
        instance, problem, digest = _model(task.path, task.cones)
    except InputError as exc:
        for s, p, seed in task.runs:
            yield _error_row(task, s, p, seed, str(exc))
        return
    host = socket.gethostname()
    for solver, params, seed in task.runs:
        _hold(task, solver, seed)
        row = _one_run(instance, problem, task, solver, params, seed, digest)
        row["host"] = host
        row["finished"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        yield row


def run_task(task: Task) -> list[dict]:
    """The rows of all of a task's runs (:func:`iter_task`)."""
    return list(iter_task(task))


# --------------------------------------------------------------------------------------------
# The results file


def read_results(folder: str | os.PathLike, *, repair: bool = False) -> list[dict]:
    """The rows of ``folder/results.jsonl``.

    A last line without its newline is what an interrupted write leaves: it is ignored, and with
    ``repair`` cut from the file so that appending starts on a fresh line.  Any other line that
    is not a row is refused.
    """
    path = Path(folder) / RESULTS
    if not path.exists():
        return []
    data = path.read_bytes()
    complete = data[: data.rfind(b"\n") + 1]
    if repair and len(complete) != len(data):
        with open(path, "r+b") as handle:
            handle.truncate(len(complete))
    rows = []
    for number, line in enumerate(complete.decode("utf-8").splitlines(), 1):
        # every row is kept, superseded ones too (:func:`current_rows` picks the last of a run)
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}:{number}", f"not a JSON row ({exc.msg})") from None
        if not isinstance(row, dict) or any(k not in row for k in KEY_FIELDS + ("verified",)):
            raise InputError(f"{path}:{number}", "is not a bench row (needs "
                             + ", ".join(KEY_FIELDS + ("verified",)) + ")")
        rows.append(row)
    return rows


def append_rows(folder: str | os.PathLike, rows: Iterable[dict]) -> None:
    """Append rows to ``results.jsonl``, flushed and synced so a crash keeps them."""
    with open(Path(folder) / RESULTS, "a", encoding="utf-8") as handle:
        for row in rows:
            handle.write(json.dumps(row, sort_keys=True) + "\n")
        handle.flush()
        os.fsync(handle.fileno())


def machine() -> dict:
    """Where a bench ran: host, platform, Python, cores."""
    return {"host": socket.gethostname(), "platform": platform.platform(),
            "python": platform.python_version(), "cpus": os.cpu_count()}


def record_command(folder: str | os.PathLike, command: str, engine: str) -> None:
    """Add this invocation to ``bench.json`` (the commands that wrote the results)."""
    path = Path(folder) / CONFIG
    config = json.loads(path.read_text()) if path.exists() else {"commands": []}
    config["commands"].append({"command": command, "engine": engine, "machine": machine(),
                               "started": datetime.datetime.now(datetime.UTC)
                               .isoformat(timespec="seconds")})
    write_text_atomic(path, json.dumps(config, indent=1) + "\n", overwrite=True)


# --------------------------------------------------------------------------------------------
# Engines


def _worker_main(conn) -> None:
    """A local worker process: tasks in, one ``("row", row)`` per run and ``("done",)`` per
    task out.  It ignores SIGINT: Ctrl-C reaches the whole process group, and the parent, which
    handles it, stops its workers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        for row in iter_task(task):
            conn.send(("row", row))
        conn.send(("done",))


def _death(exitcode: int | None) -> str:
    """Why a worker process ended, in words."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        why = f"killed by {name}"
        if -exitcode == signal.SIGKILL:
            why += " (the out-of-memory killer sends it)"
        return why
    return f"exit status {exitcode}"


class _Worker:
    """One local worker process and the task it is running."""

    def __init__(self, context):
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child,), daemon=True,
                                       name="tcover-bench-worker")
        self.process.start()
        child.close()
        self.task: Task | None = None
        self.reported = 0  # rows of the task received so far

    def give(self, task: Task) -> None:
        self.task, self.reported = task, 0
        self.conn.send(task)

    def stop(self) -> None:
        if self.process.is_alive():
            self.process.terminate()
        self.process.join(5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(5)
        self.conn.close()


def run_local(tasks: Sequence[Task], workers: int) -> Iterator[list[dict]]:
    """Rows of each run as it finishes, on ``workers`` local processes (1: in this one).

    A worker process that dies (SIGKILL from the out-of-memory killer, a crash in a native
    library) is noticed by its process sentinel: the run it was doing becomes an erred row
    saying how the worker died, the task's runs after it go back to the queue, and a new worker
    takes its place.  Leaving the generator (also on an interrupt) stops the workers.
    """
    if workers <= 1 or len(tasks) <= 1:
        for task in tasks:
            for row in iter_task(task):
                yield [row]
        return
    # spawn, not fork: OR-Tools and numba keep threads that a forked child must not inherit.
    context = multiprocessing.get_context("spawn")
    queue = collections.deque(tasks)
    pool = [_Worker(context) for _ in range(min(workers, len(tasks)))]
    try:
        while True:
            for worker in pool:
                if worker.task is None and queue:
                    worker.give(queue.popleft())
            busy = [w for w in pool if w.task is not None]
            if not busy:
                return
            ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy]))
            for worker in busy:
                dead = worker.process.sentinel in ready
                rows = []
                try:
                    while worker.conn.poll():  # read what it sent, also before it died
                        message = worker.conn.recv()
                        if message[0] == "row":
                            rows.append(message[1])
                            worker.reported += 1
                        else:
                            worker.task = None
                except Exception:  # noqa: BLE001 - EOF, or a message cut short by its death
                    dead = True
                if rows:
                    yield rows
                if dead or not worker.process.is_alive():
                    worker.process.join(5)  # reaped, so that its exit code is known
                    task = worker.task
                    if task is not None and worker.reported < len(task.runs):
                        solver, params, seed = task.runs[worker.reported]
                        yield [_error_row(task, solver, params, seed,
                                          "the worker process running it died ("
                                          f"{_death(worker.process.exitcode)})")]
                        rest = task.runs[worker.reported + 1:]
                        if rest:
                            queue.appendleft(dataclasses.replace(task, runs=rest))
                    worker.stop()
                    pool[pool.index(worker)] = _Worker(context)
    finally:
        for worker in pool:
            worker.stop()


def run_dask(tasks: Sequence[Task], client) -> Iterator[list[dict]]:
    """Rows of each task as it finishes, on the Dask distributed cluster of ``client`` (a
    :class:`distributed.Client`, :func:`tcover.model.cluster.connect`)."""
    from distributed import as_completed  # the optional dask extra (a client exists: it is in)

    futures = {client.submit(run_task, task, pure=False): task for task in tasks}
    try:
        for future in as_completed(futures, loop=client.loop):
            try:
                rows = future.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the task's workers died
                task = futures[future]
                rows = [_error_row(task, solver, params, seed, "on the cluster: "
                                   f"{type(exc).__name__}: {exc}")
                        for solver, params, seed in task.runs]
            yield rows
    finally:
        for future in futures:  # what is left after an interrupt
            future.cancel()


def bench(folder: str | os.PathLike, output: str | os.PathLike, solvers: Sequence[str], *,
          uavs: Sequence[int] | None = None, grid: Mapping[str, Sequence[str]] = {},
          seeds: int = 1, cones: bool = False, time_limit: float | None = None,
          workers: int = 1, scheduler: str | None = None, command: str = "",
          progress: Callable[[int, int], None] | None = None) -> dict:
    """Run every run of a bench not yet in ``output/results.jsonl``; returns counts.

    Runs whose current row (:func:`current_rows`) erred are run again.  ``progress(done,
    total)`` is called after every finished run.
    """
    for name in solvers:
        get_solver(name)
    output = Path(output)
    if output.exists() and not output.is_dir():
        raise InputError(str(output), "is a file; -o names the folder for results.jsonl")
    output.mkdir(parents=True, exist_ok=True)
    rows = read_results(output, repair=True)
    done = {run_key(r) for r in current_rows(rows) if r.get("status") != "error"}
    recorded: dict[str, set] = {}
    for r in rows:
        if r.get("sha256"):
            recorded.setdefault(r["instance"], set()).add((r["sha256"], r.get("data_sha256")))
    tasks = plan_tasks(folder, solvers, uavs=uavs, grid=grid, seeds=seeds, cones=cones,
                       time_limit=time_limit, done=done, recorded=recorded)
    total = sum(len(t.runs) for t in tasks)
    counts = {"skipped": len(done), "runs": total, "verified": 0, "failed": 0}
    if not tasks:
        return counts
    # an unreachable scheduler is refused before anything is written
    client = connect(scheduler) if scheduler else None
    try:
        record_command(output, command, scheduler or f"local, {workers} processes")
        engine = run_dask(tasks, client) if client else run_local(tasks, workers)
        finished = 0
        if progress:
            progress(0, total)
        try:
            for rows in engine:
                append_rows(output, rows)
                finished += len(rows)
                counts["verified"] += sum(r["verified"] for r in rows)
                counts["failed"] += sum(not r["verified"] for r in rows)
                if progress:
                    progress(finished, total)
        finally:
            engine.close()  # stops the workers now, also on an interrupt
    finally:
        if client is not None:
            client.close(timeout=CONNECT_TIMEOUT)
    return counts

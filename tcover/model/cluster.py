"""The visibility stage on an existing Dask distributed cluster (``--scheduler ADDRESS``).

The rows of a viewpoint depend on the terrain, the targets, the sensor and that viewpoint only,
so the candidates are cut into chunks and every task computes the bit rows of one chunk with
the kernel of the local build (:func:`tcover.model.viewshed.sweep_view_bits`, through
:func:`tcover.model.visibility.view_bits`), over the whole terrain: the rows are the local build's
bit for bit (``tests/model/test_cluster.py`` compares them on a local two-worker cluster).

* The terrain's line-of-sight heights, its frame and the targets (flat index, position, and the
  normals when cones need them) go to every worker once (``Client.scatter(...,
  broadcast=True)``); a task gets that future and its chunk of viewpoints.
* A task runs the kernel on one numba thread: Dask gives every worker thread a task, so the
  cluster's threads are the parallelism (``numba.set_num_threads`` is per thread).
* The rows come back chunk by chunk into the arrays of the local process, which therefore holds
  them all, as after a local build; the workers hold the terrain and one chunk's rows each.

Workers need tcover (the same version) and numba importable: ``pip install 'tcover[dask]'`` on
every machine of the cluster.  Dask ``distributed`` itself is the ``dask`` extra, imported
where a scheduler is used (so this module loads without it); without it, or
with a scheduler that cannot be reached, :func:`connect` refuses with one line naming
``--scheduler``.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import math
import socket
from contextlib import contextmanager
from dataclasses import dataclass

import numba
import numpy as np

from tcover.errors import InputError
from tcover.formats.instance import SensorSpec
from tcover.model.terrain import Terrain
from tcover.model.visibility import Targets, view_bits

#: Seconds :func:`connect` waits for the scheduler to answer (a refused connection fails at once).
CONNECT_TIMEOUT = 5.0
#: Tasks per worker thread the candidates are cut into (more balances uneven chunks).
TASKS_PER_THREAD = 4
#: At most this many viewpoints per task (their rows travel back as one message).
MAX_CHUNK = 64


def _refuse(scheduler: str, why: str) -> InputError:
    return InputError("scheduler", f"cannot reach {scheduler}: {why}")


async def _handshake(address: str, timeout: float) -> None:
    from distributed.comm import connect as open_comm  # the optional extra

    comm = await asyncio.wait_for(open_comm(address, timeout=timeout), timeout)
    await comm.close()


def _probe(scheduler: str, timeout: float) -> None:
    """Refuse a ``tcp://`` or ``tls://`` address where no scheduler answers, within
    ``timeout`` seconds.

    Dask's client retries a refused connection until its timeout, and waits for ever on a
    listener that accepts and never answers, so first a plain TCP connection (refused: at
    once), then, for ``tcp://``, Dask's own handshake on a private event loop in a thread of
    its own (cancelled after ``timeout``).  Other schemes are left to the client.
    """
    from distributed.comm.addressing import parse_address, parse_host_port  # optional extra

    try:
        scheme, location = parse_address(scheduler)
        if scheme not in ("tcp", "tls"):
            return
        host, port = parse_host_port(location)
    except ValueError as exc:
        raise _refuse(scheduler, str(exc)) from None
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise _refuse(scheduler, exc.strerror or str(exc) or type(exc).__name__) from None
    if scheme != "tcp":  # a TLS handshake needs the cluster's security settings
        return
    with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="tcover-probe") as pool:
        try:
            pool.submit(asyncio.run, _handshake(scheduler, timeout)).result()
        except TimeoutError:
            raise _refuse(scheduler, f"no Dask scheduler answered within {timeout:g} s") \
                from None
        except OSError as exc:  # CommClosedError: it answered, but not as a scheduler
            raise _refuse(scheduler, f"no Dask scheduler answered ({type(exc).__name__}: "
                          f"{exc})") from None


def connect(scheduler: str):
    """A :class:`distributed.Client` on the scheduler at ``scheduler`` (``tcp://host:port``).

    The address is probed first (:func:`_probe`): a refused connection is refused at once,
    silence after :data:`CONNECT_TIMEOUT` seconds.

    Raises
    ------
    InputError
        ``--scheduler: needs Dask distributed ...`` without the ``dask`` extra, ``--scheduler:
        cannot reach ADDRESS: why`` when the connection is refused, no scheduler answers there
        in :data:`CONNECT_TIMEOUT` seconds or the address is malformed.
    """
    try:
        from distributed import Client
    except ImportError:
        raise InputError("scheduler", "needs Dask distributed (pip install "
                         "'tcover[dask]')") from None
    _probe(scheduler, CONNECT_TIMEOUT)
    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - OSError, ValueError, even AssertionError
        why = str(exc).strip() or type(exc).__name__
        raise _refuse(scheduler, why) from None


@contextmanager
def client_for(scheduler):
    """``scheduler`` as a client for the length of a ``with``: an address is connected to (and
    the connection closed after), an existing client is used as it is."""
    if scheduler is None or hasattr(scheduler, "submit"):
        yield scheduler
        return
    client = connect(str(scheduler))
    try:
        yield client
    finally:
        client.close(timeout=CONNECT_TIMEOUT)


@dataclass(frozen=True)
class _Grid:
    """What a task needs besides its viewpoints (sent to every worker once)."""

    los_heights: np.ndarray
    x0: float
    y0: float
    dx: float
    dy: float
    target_flat: np.ndarray
    target_xyz: np.ndarray
    normals: np.ndarray  # (V, 3) with cones, else (0, 3): the kernel reads them for cones only


def _rows_task(grid: _Grid, points: np.ndarray, sensor: SensorSpec):
    """Worker side: the packed normal and partial rows of ``points`` (the local kernel, one
    numba thread)."""
    terrain = Terrain(heights=grid.los_heights, valid=np.ones(grid.los_heights.shape, bool),
                      los_heights=grid.los_heights, dx=grid.dx, dy=grid.dy, x0=grid.x0,
                      y0=grid.y0)
    targets = Targets(flat=grid.target_flat, xyz=grid.target_xyz, normals=grid.normals,
                      tangent_u=grid.normals, tangent_v=grid.normals)
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return view_bits(terrain, points, targets, sensor)
    finally:
        numba.set_num_threads(previous)


def chunk_size(candidates: int, threads: int) -> int:
    """Viewpoints per task: :data:`TASKS_PER_THREAD` tasks per worker thread, at most
    :data:`MAX_CHUNK`."""
    return max(1, min(MAX_CHUNK, math.ceil(candidates / max(threads * TASKS_PER_THREAD, 1))))


def cluster_view_bits(client, terrain: Terrain, points: np.ndarray, targets: Targets,
                      sensor: SensorSpec, *, chunk: int | None = None):
    """:func:`tcover.model.visibility.view_bits` of the viewpoints ``points`` computed on the cluster of
    ``client``, ``chunk`` viewpoints a task (default :func:`chunk_size`): the same
    ``(normal_bits, partial_bits)``, bit for bit.

    Raises
    ------
    InputError
        ``--scheduler: ...`` when the cluster has no workers or a task fails there (a worker
        lost, tcover missing on a worker).
    """
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    use_cones = sensor.cones is not None
    n_bytes = (targets.flat.size + 7) // 8
    normal = np.zeros((points.shape[0], n_bytes), dtype=np.uint8)
    partial = np.zeros_like(normal) if use_cones else None
    if points.shape[0] == 0:
        return normal, partial
    threads = sum(client.nthreads().values())
    if threads == 0:
        raise InputError("scheduler", "the cluster has no workers")
    chunk = chunk_size(points.shape[0], threads) if chunk is None else max(int(chunk), 1)
    grid = _Grid(los_heights=np.ascontiguousarray(terrain.los_heights, dtype=np.float64),
                 x0=terrain.x0, y0=terrain.y0, dx=terrain.dx, dy=terrain.dy,
                 target_flat=np.ascontiguousarray(targets.flat, dtype=np.int64),
                 target_xyz=np.ascontiguousarray(targets.xyz, dtype=np.float64),
                 normals=(np.ascontiguousarray(targets.normals, dtype=np.float64) if use_cones
                          else np.zeros((0, 3))))
    from distributed import as_completed  # optional extra (a client exists: it is in)

    futures = {}
    try:
        shared = client.scatter(grid, broadcast=True, hash=False)
        futures = {client.submit(_rows_task, shared, points[start:start + chunk], sensor,
                                 pure=False): start
                   for start in range(0, points.shape[0], chunk)}
        for future in as_completed(futures, loop=client.loop):
            start = futures.pop(future)
            rows_normal, rows_partial = future.result()
            normal[start:start + rows_normal.shape[0]] = rows_normal
            if use_cones:
                partial[start:start + rows_partial.shape[0]] = rows_partial
            future.release()
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - KilledWorker, CommClosedError, ImportError there
        raise InputError("scheduler", f"the visibility stage failed on the cluster: "
                         f"{type(exc).__name__}: {exc}") from None
    finally:
        for future in futures:  # what is left after a failure or an interrupt
            future.cancel()
    return normal, partial

"""The visibility stage on a Dask cluster (``--scheduler``): the local build's rows bit for bit,
and one clear line when the scheduler cannot be reached or Dask is not installed."""

from __future__ import annotations

import json
import socket
import sys

import numpy as np
import pytest

from conftest import ROOT, instance_dict
from tcover.cli import main
from tcover.errors import InputError
from tcover.formats.instance import parse_instance
from tcover.model import cluster
from tcover.model.generate import generate_heights
from tcover.model.problem import build_problem
from tcover.model.visibility import terrain_targets, view_bits

distributed = pytest.importorskip("distributed")

CASES = {
    "no range": instance_dict(candidates={"stride": 1}),
    "range and cones": instance_dict(candidates={"stride": 1}, sensor={
        "range": 90, "cones": {"theta0_deg": 30, "theta_max_deg": 70}}),
    "nodata, dx != dy": instance_dict(
        terrain={"heights": [[None if (i * 7 + j * 3) % 11 == 0 else float(h)
                              for j, h in enumerate(row)]
                             for i, row in enumerate(generate_heights("ridges", 14, 17,
                                                                      relief=40, seed=3))],
                 "cell_size": [9, 13], "nodata": "nan"},
        outposts=[{"x": 20, "y": 30, "mast": 2}], candidates={"stride": 1}),
}


@pytest.fixture(scope="module")
def local_cluster():
    """Two worker processes of one thread each (the issue's local two-worker cluster)."""
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as running:
        yield running


def _same_rows(a, b) -> bool:
    if (a.partial_bits is None) != (b.partial_bits is None):
        return False
    return (np.array_equal(a.normal_bits, b.normal_bits)
            and (a.partial_bits is None or np.array_equal(a.partial_bits, b.partial_bits)))


@pytest.mark.parametrize("case", sorted(CASES))
def test_rows_through_a_two_worker_cluster_are_the_local_rows(case, local_cluster):
    instance = parse_instance(json.dumps(CASES[case]))
    local = build_problem(instance)
    remote = build_problem(instance, scheduler=local_cluster.scheduler_address)
    assert local.visibility.n_candidates > 10
    assert local.visibility.normal_bits.any()
    assert _same_rows(local.visibility, remote.visibility)
    assert remote.coverage.n_coverable == local.coverage.n_coverable


def test_chunks_of_any_size_give_the_same_rows(local_cluster):
    """One viewpoint a task, a few, more than there are: the rows do not depend on the cut."""
    problem = build_problem(parse_instance(json.dumps(CASES["range and cones"])))
    terrain, points = problem.terrain, problem.candidates.xyz
    targets = terrain_targets(terrain)
    sensor = problem.instance.sensor
    normal, partial = view_bits(terrain, points, targets, sensor)
    with distributed.Client(local_cluster.scheduler_address) as client:
        for chunk in (1, 7, 10_000):
            got = cluster.cluster_view_bits(client, terrain, points, targets, sensor, chunk=chunk)
            assert np.array_equal(got[0], normal) and np.array_equal(got[1], partial)
        # a client is used as it is, and left open
        remote = build_problem(problem.instance, scheduler=client)
        assert _same_rows(remote.visibility, problem.visibility)
        assert client.status == "running"


def test_the_chunk_size_gives_every_worker_thread_a_few_tasks():
    assert cluster.chunk_size(1000, 2) == 64
    assert cluster.chunk_size(100, 2) == 13
    assert cluster.chunk_size(3, 8) == 1


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_an_unreachable_scheduler_is_refused_before_any_stage(monkeypatch):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 0.5)
    address = f"tcp://127.0.0.1:{_closed_port()}"
    stages = []
    with pytest.raises(InputError, match=rf"^scheduler: cannot reach {address}: "):
        build_problem(parse_instance(json.dumps(instance_dict())), scheduler=address,
                      progress=stages.append)
    assert stages == []
    with pytest.raises(InputError, match=r"^scheduler: cannot reach nonsense: .*port"):
        build_problem(parse_instance(json.dumps(instance_dict())), scheduler="nonsense")


def test_without_distributed_the_option_says_what_to_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    with pytest.raises(InputError, match=r"^scheduler: needs Dask distributed \(pip install "
                       r"'tcover\[dask\]'\)$"):
        cluster.connect("tcp://127.0.0.1:8786")
    assert main(["info", str(ROOT / "instances" / "demo.json"), "--quiet", "--scheduler",
                 "tcp://127.0.0.1:8786"]) == 2
    assert capsys.readouterr().err == ("tcover: error: --scheduler: needs Dask distributed "
                                       "(pip install 'tcover[dask]')\n")


def _argv(command: str, tmp_path, address: str) -> list[str]:
    if command == "bench":
        suite = tmp_path / "suite"
        suite.mkdir()
        (suite / "small.json").write_text(json.dumps(instance_dict()))
        return ["bench", str(suite), "-o", str(tmp_path / "out"), "--solvers", "pdv",
                "--scheduler", address, "--quiet"]
    argv = [command, str(ROOT / "instances" / "demo.json"), "--scheduler", address, "--quiet"]
    return argv + (["--solver", "pdv"] if command == "solve" else [])


@pytest.mark.parametrize("command", ["info", "solve", "bench"])
def test_a_refused_connection_is_refused_at_once(command, tmp_path, monkeypatch, capsys):
    """Dask's client retries a refused connection until its timeout; the probe does not: with a
    60 s timeout the answer is "Connection refused", long before the timeout."""
    import time

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 60.0)
    address = "tcp://127.0.0.1:1"
    start = time.monotonic()
    assert main(_argv(command, tmp_path, address)) == 2
    assert time.monotonic() - start < 60.0  # it did not wait for the timeout
    err = capsys.readouterr().err
    assert err == f"tcover: error: --scheduler: cannot reach {address}: Connection refused\n"
    assert not (tmp_path / "out" / "bench.json").exists()  # a bench writes nothing


def test_a_listener_that_never_answers_is_refused_after_the_timeout(monkeypatch):
    """A port that accepts connections but never speaks Dask: the client alone waits for ever
    there; the probe's handshake gives up after CONNECT_TIMEOUT."""
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 0.5)
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(8)  # the kernel accepts; nobody ever reads or writes
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        with pytest.raises(InputError, match=rf"^scheduler: cannot reach {address}: no Dask "
                           r"scheduler answered within 0\.5 s$"):
            cluster.connect(address)


@pytest.mark.slow
def test_a_bad_scheduler_leaves_one_line_and_nothing_at_exit(tmp_path):
    """In a process of its own, so that what the client's destructor or the interpreter's exit
    would print is seen too."""
    import subprocess

    process = subprocess.run([sys.executable, "-m", "tcover.cli", *_argv("solve", tmp_path,
                                                                         "tcp://127.0.0.1:1")],
                             capture_output=True, text=True, cwd=ROOT, timeout=120, check=False)
    assert process.returncode == 2
    assert process.stderr == ("tcover: error: --scheduler: cannot reach tcp://127.0.0.1:1: "
                              "Connection refused\n")

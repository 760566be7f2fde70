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
    with pytest.raises(InputError, match=rf"^--scheduler: cannot reach {address}: "):
        build_problem(parse_instance(json.dumps(instance_dict())), scheduler=address,
                      progress=stages.append)
    assert stages == []
    with pytest.raises(InputError, match=r"^--scheduler: cannot reach nonsense: .*port"):
        build_problem(parse_instance(json.dumps(instance_dict())), scheduler="nonsense")


@pytest.mark.parametrize("command", ["info", "solve"])
def test_the_commands_refuse_an_unreachable_scheduler_with_one_line(command, monkeypatch,
                                                                      capsys):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 0.5)
    address = f"tcp://127.0.0.1:{_closed_port()}"
    argv = [command, str(ROOT / "instances" / "demo.json"), "--scheduler", address, "--quiet"]
    if command == "solve":
        argv += ["--solver", "pdv"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"tcover: error: --scheduler: cannot reach "
                                               f"{address}: ")


def test_without_distributed_the_option_says_what_to_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    with pytest.raises(InputError, match=r"^--scheduler: needs Dask distributed \(pip install "
                       r"'tcover\[dask\]'\)$"):
        cluster.connect("tcp://127.0.0.1:8786")
    assert main(["info", str(ROOT / "instances" / "demo.json"), "--quiet", "--scheduler",
                 "tcp://127.0.0.1:8786"]) == 2
    assert capsys.readouterr().err == ("tcover: error: --scheduler: needs Dask distributed "
                                       "(pip install 'tcover[dask]')\n")

"""The cooperative deadline: limits, interrupts, the distance oracle's checks, Ctrl-C handling."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

import instances
from conftest import build
from tcover import deadline
from tcover.deadline import Deadline, DeadlineExpired, sigint_interrupts, wait_for
from tcover.model.distances import DistanceOracle


def test_a_deadline_expires_by_time_or_by_interrupt():
    unlimited = Deadline()
    assert not unlimited.limited and not unlimited.expired()
    assert unlimited.remaining() == float("inf") and unlimited.seconds() is None
    assert unlimited.seconds(5.0) == 5.0
    soon = Deadline(0.05)
    assert soon.limited and not soon.expired() and 0 < soon.remaining() <= 0.05
    time.sleep(0.06)
    assert soon.expired() and soon.remaining() == 0.0
    with pytest.raises(DeadlineExpired, match="time limit"):
        soon.check()
    token = Deadline()
    token.interrupt()
    assert token.expired() and token.interrupted and token.remaining() == 0.0
    with pytest.raises(DeadlineExpired, match="interrupted"):
        token.check()


def test_a_narrowed_deadline_ends_no_later_and_shares_the_interrupt():
    outer = Deadline(10.0)
    inner = outer.within(0.01)
    wide = outer.within(100.0)
    assert inner.end <= outer.end and wide.end == outer.end
    assert outer.within(None).end == outer.end
    time.sleep(0.02)
    assert inner.expired() and not outer.expired()
    notes = []
    root = Deadline(progress=notes.append)
    child = root.within(1.0)
    child.note("milp: HiGHS MILP")
    assert notes == ["milp: HiGHS MILP"]
    child.interrupt()
    assert root.interrupted and root.expired()


def test_the_current_deadline_is_unlimited_outside_a_solve():
    assert not deadline.current().limited and not deadline.current().expired()
    token = Deadline(5.0)
    with deadline.active(token):
        assert deadline.current() is token
    assert deadline.current() is not token


@pytest.fixture(scope="module")
def demo():
    return build(instances.demo())


def test_rows_are_the_same_alone_or_in_batches(demo):
    nodes = demo.candidates.graph_node[:20]
    alone = DistanceOracle(demo.graph, demo.candidates.graph_node)
    rows = np.stack([alone.site_row(n) for n in nodes])
    batched = DistanceOracle(demo.graph, demo.candidates.graph_node)
    batched.site_rows(nodes[:2])  # times a row, so the rest go in larger batches
    assert batched._batch_size() > 1
    np.testing.assert_array_equal(batched.site_rows(nodes), rows)


def test_the_oracle_stops_at_the_deadline_and_keeps_its_rows(demo):
    oracle = DistanceOracle(demo.graph, demo.candidates.graph_node)
    nodes = demo.candidates.graph_node
    token = Deadline()
    with deadline.active(token):
        oracle.site_rows(nodes[:3])
        token.interrupt()
        with pytest.raises(DeadlineExpired):
            oracle.site_rows(nodes[:10])
        with pytest.raises(DeadlineExpired):
            oracle.site_row(nodes[5])
        # rows computed before are still there, and asking for them costs nothing
        assert all(oracle.has_site_row(n) for n in nodes[:3])
        assert not oracle.has_site_row(nodes[5])
        assert oracle.site_rows(nodes[:3]).shape == (3, len(nodes))
    # outside the solve nothing stops it: the geometry of a plan is always made
    assert oracle.site_rows(nodes[:10]).shape == (10, len(nodes))


def test_wait_for_stops_a_blocking_call_when_interrupted():
    release = threading.Event()
    token = Deadline()
    threading.Timer(0.2, token.interrupt).start()
    # unstopped, each call below blocks 30 s: ending well before that is the stop's doing (how
    # soon is the machine's business; 10 s is a cap no machine reaches)
    start = time.perf_counter()
    assert wait_for(lambda: release.wait(30) and "stopped", release.set, token) == "stopped"
    assert time.perf_counter() - start < 10.0

    # past the time limit a call deaf to its own limit is stopped too, a little later
    release = threading.Event()
    start = time.perf_counter()
    wait_for(lambda: release.wait(30), release.set, Deadline(0.1))
    assert 0.1 <= time.perf_counter() - start < 10.0

    def broken():
        raise ValueError("inside")

    with pytest.raises(ValueError, match="inside"):
        wait_for(broken, lambda: None, Deadline())


@pytest.mark.skipif(threading.current_thread() is not threading.main_thread(),
                    reason="signal handlers need the main thread")
def test_sigint_interrupts_then_raises_and_the_old_handler_comes_back():
    before = signal.getsignal(signal.SIGINT)
    token = Deadline()
    with pytest.raises(KeyboardInterrupt):
        with sigint_interrupts(token):
            os.kill(os.getpid(), signal.SIGINT)  # the first: an interrupt, no exception
            deadline_passed = time.monotonic() + 5
            while not token.interrupted and time.monotonic() < deadline_passed:
                time.sleep(0.01)
            assert token.interrupted
            os.kill(os.getpid(), signal.SIGINT)  # the second: stop at once
            time.sleep(5)
    assert signal.getsignal(signal.SIGINT) is before

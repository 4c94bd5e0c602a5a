"""node_main: the one init/spin/signal/shutdown path of every ILC process (domain 76)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
import rclpy
from ilc_ros_common.node_main import RosSession, run_node
from ilc_ros_common.speedups.blas_threads import (
    THREAD_ENV,
    blas_threads_from_env,
    limit_blas_threads,
    single_threaded_env,
)
from rclpy.context import Context

DOMAIN_ID = 76


@pytest.mark.parametrize("events", [False, True])
def test_a_signal_stops_the_session_and_the_old_handlers_come_back(events):
    """... with either executor (``events``: rclpy's EventsExecutor, the learner's)."""
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with RosSession(["test"], domain_id=DOMAIN_ID, context=Context(),
                    events_executor=events) as session:
        assert ("EventsExecutor" in type(session.executor).__name__) == events
        node = session.add(rclpy.create_node("session_probe", context=session.context))
        ticks = []
        node.create_timer(0.01, lambda: ticks.append(1))
        assert session.spin_until(lambda: len(ticks) >= 3, 5.0)  # it spins the node
        assert not session.spin_until(lambda: False, 0.1)  # timeout: False
        os.kill(os.getpid(), signal.SIGTERM)
        t0 = time.monotonic()
        assert not session.spin_until(lambda: False)  # no timeout: only the signal ends it
        assert time.monotonic() - t0 < 2.0
        assert session.signal == signal.SIGTERM and session.stopped
    assert not session.context.ok() and not session.nodes
    assert {s: signal.getsignal(s) for s in before} == before


def _run(code: str, *args: str) -> subprocess.Popen:
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code), *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


NODE = """
    import sys
    import rclpy
    from ilc_ros_common.node_main import run_node
    def make():
        node = rclpy.create_node("node_main_test")
        node.create_timer(0.05, lambda: print("spinning", flush=True))
        return node
    sys.exit(run_node(make, sys.argv[:1], events_executor=sys.argv[1:] == ["events"]))
"""


@pytest.mark.parametrize("executor", ["single", "events"])
def test_run_node_spins_until_sigint_and_exits_cleanly(executor):
    proc = _run(NODE, executor)
    assert proc.stdout.readline().strip() == "spinning"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "Traceback" not in err


@pytest.mark.parametrize("error,code,line", [
    ("ValueError(\"robot.description 'nope' is not a shipped robot\")", 2,
     "some-node: robot.description 'nope' is not a shipped robot"),  # bad input
    ("RuntimeError('no MuJoCo')", 1, "some-node: no MuJoCo"),  # cannot start otherwise
])
def test_a_node_that_cannot_start_exits_with_one_line(error, code, line):
    proc = _run(f"""
        import sys
        from ilc_ros_common.node_main import run_node
        def make():
            raise {error}
        sys.exit(run_node(make, sys.argv, prog="some-node"))
    """)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code
    assert err.strip() == line


def test_run_node_returns_what_the_body_returns(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(DOMAIN_ID))  # run_node's default context reads it
    with_body = []

    def body(node, session) -> int:
        with_body.append((node.get_name(), session.context.ok()))
        return 7

    code = run_node(lambda: rclpy.create_node("body_test"), ["test"], body=body)
    assert code == 7 and with_body == [("body_test", True)]
    assert not rclpy.ok()  # the default context is shut down again


def _blas_threads() -> list[int]:
    import scipy.linalg  # noqa: F401 (loads scipy's BLAS, with pip's wheels beside numpy's)
    from threadpoolctl import threadpool_info
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def test_a_node_runs_its_blas_on_one_thread_and_gives_the_threads_back():
    # In a process of its own (rclpy's default context cannot be initialized twice in one),
    # without the environment that would size the pools, which start at two threads each.
    env = {k: v for k, v in os.environ.items() if k not in THREAD_ENV}
    env["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent("""
        import json
        import sys
        import rclpy
        import scipy.linalg
        from threadpoolctl import threadpool_info, threadpool_limits
        from ilc_ros_common.node_main import run_node
        def blas():
            return json.dumps([i["num_threads"] for i in threadpool_info()
                               if i["user_api"] == "blas"])
        def body(node, session):
            print("in", blas(), flush=True)
            return 0
        threadpool_limits(2, user_api="blas")  # two threads each, also on a one-CPU machine
        print("before", blas(), flush=True)
        code = run_node(lambda: rclpy.create_node("blas_test"), sys.argv, body=body)
        print("after", blas(), flush=True)
        sys.exit(code)
    """)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    seen = {k: json.loads(v) for k, v in (line.split(" ", 1) for line in out.splitlines())}
    assert seen["before"] and set(seen["before"]) == {2}
    assert seen["in"] == [1] * len(seen["before"]) and seen["after"] == seen["before"]


def test_blas_threads_sized_by_the_environment_are_left_alone(monkeypatch):
    from threadpoolctl import threadpool_limits
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    assert blas_threads_from_env() == "OPENBLAS_NUM_THREADS"
    with threadpool_limits(2, user_api="blas"):  # two threads, also on a one-CPU machine
        before = _blas_threads()
        assert set(before) == {2}
        with limit_blas_threads():
            assert _blas_threads() == before
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", " ")  # empty: not a size
    assert blas_threads_from_env() is None
    with pytest.raises(ValueError, match=">= 1"):
        limit_blas_threads(0)


def test_each_blas_is_left_alone_only_by_its_own_variables(monkeypatch):
    from threadpoolctl import threadpool_limits
    for name in THREAD_ENV:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "2")  # sizes MKL; the wheels' BLAS is OpenBLAS
    assert blas_threads_from_env(blas="openblas") is None
    assert blas_threads_from_env(blas="mkl") == "MKL_NUM_THREADS"
    assert blas_threads_from_env() == "MKL_NUM_THREADS"
    with threadpool_limits(2, user_api="blas"):
        before = _blas_threads()
        assert before and set(before) == {2}
        with limit_blas_threads():
            assert _blas_threads() == [1] * len(before)
        assert _blas_threads() == before
    env = {"MKL_NUM_THREADS": "4"}
    single_threaded_env(env)
    assert env == {"MKL_NUM_THREADS": "4", "OPENBLAS_NUM_THREADS": "1"}
    monkeypatch.setenv("OMP_NUM_THREADS", "2")  # sizes OpenBLAS as well
    assert blas_threads_from_env(blas="openblas") == "OMP_NUM_THREADS"
    with threadpool_limits(2, user_api="blas"):
        with limit_blas_threads():
            assert set(_blas_threads()) == {2}


def test_processes_to_start_get_one_blas_thread_unless_their_environment_says():
    env = {"PATH": "/usr/bin"}
    single_threaded_env(env)
    assert env == {"PATH": "/usr/bin", "OPENBLAS_NUM_THREADS": "1"}
    sized = {"OMP_NUM_THREADS": "4"}
    single_threaded_env(sized)
    assert sized == {"OMP_NUM_THREADS": "4"} and blas_threads_from_env(sized) == "OMP_NUM_THREADS"
    code = "import numpy, threadpoolctl; print(threadpoolctl.threadpool_info()[0]['num_threads'])"
    child = {k: v for k, v in os.environ.items() if k not in THREAD_ENV}
    single_threaded_env(child)
    out = subprocess.run([sys.executable, "-c", code], env=child, capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == "1"  # numpy's OpenBLAS loaded with one thread

"""The speed machinery's switches (no ROS): the runner's settings of its node processes'
environment and priorities, placement from the first reference on, the profile a no-op when
off and summed per key when on."""

from __future__ import annotations

import os
import sys

import pytest
from ilc_ros_common.speedups import enable_runner
from ilc_ros_common.speedups.cpu_placement import thread_ids
from ilc_ros_common.speedups.profile import PROFILE_ENV, Profile


def test_the_runner_sets_the_node_environment_and_the_learners_priority():
    env: dict[str, str] = {}
    speed = enable_runner(env, pin_cpus=False, profile=True, echo=lambda _line: None)
    assert env == {"OPENBLAS_NUM_THREADS": "1", "MUJOCO_GL": "disable", PROFILE_ENV: "1"}
    assert speed.nice("ilc_learner") == 10 and speed.nice("robot_sim") == 0  # not placed
    kept = {"OPENBLAS_NUM_THREADS": "3"}
    enable_runner(kept, pin_cpus=False, learner_nice=4, echo=lambda _line: None)
    assert kept["OPENBLAS_NUM_THREADS"] == "3" and PROFILE_ENV not in kept
    assert enable_runner({}, pin_cpus=False, learner_nice=4).nice("ilc_learner") == 4


@pytest.mark.skipif(not sys.platform.startswith("linux") or len(os.sched_getaffinity(0)) < 2,
                    reason="per-thread affinity on two CPUs or more")
def test_placement_starts_with_the_first_reference_and_restores_the_threads():
    before = {t: os.sched_getaffinity(t) for t in thread_ids()}
    with enable_runner({}, echo=lambda _line: None) as speed:
        speed.place({}, 0, False)  # start-up: every CPU
        assert {t: os.sched_getaffinity(t) for t in thread_ids()} == before
        speed.place({}, 1, True)  # a run goes: the runner beside the other nodes
        assert os.sched_getaffinity(0) == set(speed.layout.others)
        speed.place({}, 1, False)  # between runs: on the simulator's CPU
        assert os.sched_getaffinity(0) == set(speed.layout.simulator)
    assert os.sched_getaffinity(0) == before[os.getpid()]


def test_the_profile_sums_per_key_only_when_on():
    off = Profile()
    off.add("a", 1.0)
    with off.timed("b"):
        pass
    assert off.take() == {}
    on = Profile(enabled=True)
    on.add("a", 0.25)
    on.add("a", 0.5)
    with on.timed("b"):
        pass
    figures = on.take()
    assert figures["a"] == 0.75 and figures["b"] >= 0.0 and on.take() == {}

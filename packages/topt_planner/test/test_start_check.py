"""Physical runs in the planner's protocol: the start check, approach moves, the learner's refusals,
and the references' shape (feed-forward, rate), with real plans of planar2 (no DDS)."""

from __future__ import annotations

import numpy as np
import pytest
from robot_path.approach import REST_VELOCITY
from robot_path.model_correction import ModelCorrection
from robot_path.params import ParamsError
from robot_path.path_correction import PathCorrection
from robot_path.reference import validate_reference
from topt_planner.iteration_planner import IterationPlanner
from topt_planner.outgoing_reference import OutgoingSettings, kept_samples, outgoing_reference
from topt_planner.planner import PlannerSettings
from topt_planner.planner_params import outgoing_settings_from_params
from topt_planner.planner_protocol import (
    MAX_APPROACHES,
    MAX_REFUSALS,
    Plan,
    PlannerProtocol,
    ProtocolSettings,
    Publish,
    Report,
    refused_run,
)

DELAY, RECOVERY, RETRY, TOL = 0.5, 1.0, 10.0, 0.01
STILL = np.zeros(2)
NAMES = ("joint1", "joint2")


@pytest.fixture(scope="module")
def planner(planar2, planar2_path) -> IterationPlanner:
    return IterationPlanner(planar2, planar2_path, PlannerSettings(grid_intervals=100))


class Loop:
    """A protocol with the start check and the planner its Plan actions run on."""

    def __init__(self, planner: IterationPlanner, start_check: bool = True, **outgoing) -> None:
        self.planner = planner
        self.p = PlannerProtocol(planner.robot, ProtocolSettings(
            start_delay=DELAY, recovery_wait=RECOVERY, retry_timeout=RETRY,
            outgoing=OutgoingSettings(**outgoing), start_check=start_check,
            start_tolerance=TOL))
        self.start = planner.path.q(np.array([0.0]))[0]
        self.end = planner.path.q(np.array([1.0]))[0]

    def run(self, plan: Plan, now: float) -> list:
        c = plan.correction
        return self.p.plan_finished(self.planner.plan(plan.iteration, c and c.alpha), 0.01, now)

    def open_gate(self) -> list:
        (plan,) = self.p.start()
        self.run(plan, 0.0)
        self.p.gate("", 0.0)
        return self.p.gate("", RECOVERY)


def published(actions) -> list[Publish]:
    return [a for a in actions if isinstance(a, Publish)]


def reports(actions, level: str) -> list[Report]:
    return [a for a in actions if isinstance(a, Report) and a.level == level]


def correction(robot, iteration: int) -> ModelCorrection:
    return ModelCorrection(PathCorrection(np.linspace(0, 1, 11), np.full((11, robot.dof), 0.2),
                                          robot.joint_names, iteration))


def test_a_run_starts_after_an_approach_from_the_measured_position(planner):
    loop = Loop(planner)
    p, robot = loop.p, planner.robot
    out = loop.open_gate()
    assert p.started and not published(out) and reports(out, "ok")[0].message == "solved"
    assert p.tick(RECOVERY) == []
    assert [a.text for a in p.tick(RECOVERY + 5.0)] == [
        "iteration 0: waiting 5 s for a joint state at rest"]
    # moving, or at rest away from the start: the first sample at rest decides
    assert p.joint_state(3.0, NAMES, loop.end, np.array([0.0, 3 * REST_VELOCITY]), 2.0) == []
    out = p.joint_state(3.1, NAMES, loop.end, STILL, 2.1)
    (approach,) = published(out)
    assert approach.approach and approach.frame_id == "ilc_approach=0"
    assert approach.iteration == 0 and approach.stamp == pytest.approx(3.1 + DELAY)
    ref = approach.reference
    validate_reference(ref, robot.joint_names, robot.limits)
    assert np.array_equal(ref.positions[0], loop.end)
    assert np.allclose(ref.positions[-1], loop.start, atol=1e-12)
    assert ref.effort is not None and np.abs(ref.velocities[[0, -1]]).max() < 1e-12
    end = approach.stamp + ref.duration
    # at the start but stamped before the approach's end: not yet
    assert p.joint_state(end - 0.01, NAMES, loop.start, STILL, 3.0) == []
    out = p.joint_state(end, NAMES, loop.start + 0.5 * TOL, STILL, 3.1)
    (run,) = published(out)
    assert not run.approach and run.frame_id == "ilc_iteration=0" and not run.retry
    assert run.stamp == pytest.approx(end + DELAY) and run.result.ok
    assert run.reference.t.size == run.result.trajectory.t.size
    # the next iteration checks after the run's end
    (plan,) = [a for a in p.correction(correction(robot, 0)) if isinstance(a, Plan)]
    assert not published(loop.run(plan, 4.0))
    run_end = run.stamp + run.reference.duration
    assert p.joint_state(run_end - 1e-3, NAMES, loop.start, STILL, 5.0) == []
    (approach,) = published(p.joint_state(run_end, NAMES, loop.end, STILL, 5.1))
    assert approach.frame_id == "ilc_approach=1"


def test_three_approaches_without_arriving_start_no_run(planner):
    loop = Loop(planner)
    p = loop.p
    loop.open_gate()
    stamp = 1.0
    for _ in range(MAX_APPROACHES):
        (approach,) = published(p.joint_state(stamp, NAMES, loop.end, STILL, 2.0))
        assert approach.approach
        stamp = approach.stamp + approach.reference.duration
    out = p.joint_state(stamp, NAMES, loop.end, STILL, 3.0)
    assert not published(out)
    (error,) = reports(out, "error")
    assert error.message.startswith("iteration 0: the arm is not at the path start after 3 "
                                    "approach moves (joint ")
    assert error.values == {"iteration": 0}
    assert p.joint_state(stamp + 1.0, NAMES, loop.start, STILL, 4.0) == []  # nothing waits any more


def test_an_approach_that_fails_its_check_is_never_published(planner):
    loop = Loop(planner)
    p, robot = loop.p, planner.robot
    loop.open_gate()
    outside = loop.end.copy()
    outside[1] = robot.limits.upper[1] + 0.2
    out = p.joint_state(1.0, NAMES, outside, STILL, 2.0)
    assert not published(out)
    (error,) = reports(out, "error")
    assert error.message.startswith(f"iteration 0: approach move refused: approach measured "
                                    f"position of joint '{robot.joint_names[1]}'")


def test_a_refused_run_is_repeated_through_the_start_check(planner):
    loop = Loop(planner)
    p = loop.p
    loop.open_gate()
    (run,) = published(p.joint_state(1.0, NAMES, loop.start, STILL, 2.0))
    assert not run.approach
    assert p.learner_refused(1, "iteration 1: refusing to learn: x", 3.0) == []  # not run 1
    out = p.learner_refused(0, "iteration 0: refusing to learn: the run never left the start",
                            3.0)
    (warn,) = reports(out, "warn")
    assert warn.values == {"iteration": 0, "retry": 1} and not published(out)
    assert warn.message == ("iteration 0: the learner refused the run (iteration 0: refusing to "
                            "learn: the run never left the start); publishing its reference "
                            "again (retry 1)")
    assert p.learner_refused(0, "again", 3.1) == []  # already repeating
    run_end = run.stamp + run.reference.duration
    (approach,) = published(p.joint_state(run_end + 0.2, NAMES, loop.end, STILL, 4.0))
    assert approach.frame_id == "ilc_approach=0"
    start = approach.stamp + approach.reference.duration
    (again,) = published(p.joint_state(start, NAMES, loop.start, STILL, 5.0))
    assert again.retry and again.frame_id == "ilc_iteration=0"
    for n in range(2, MAX_REFUSALS + 1):
        assert reports(p.learner_refused(0, "no", 6.0), "warn")[0].values["retry"] == n
        assert published(p.joint_state(1e3 * n, NAMES, loop.start, STILL, 6.0))[0].retry
    (error,) = reports(p.learner_refused(0, "no", 7.0), "error")
    assert error.message == "iteration 0: refused by the learner 4 times (no); not repeated again"


def test_joint_states_in_a_drivers_order_with_extra_joints(planner):
    loop = Loop(planner)
    p = loop.p
    loop.open_gate()
    # alphabetical with a finger joint: selected by name
    names = ("finger", "joint1", "joint2")
    out = p.joint_state(1.0, ("joint1",), loop.start[:1], [0.0], 2.0)
    (error,) = reports(out, "error")
    assert error.message.startswith("ignoring joint_states: joint states lack the model's "
                                    "joints ['joint2']")
    assert p.joint_state(1.1, ("joint1",), loop.start[:1], [0.0], 2.0) == []  # said once
    (approach,) = published(p.joint_state(1.2, names[::-1], [*loop.end[::-1], 0.04],
                                          [0.0, 0.0, 0.0], 2.1))
    assert np.array_equal(approach.reference.positions[0], loop.end)
    end = approach.stamp + approach.reference.duration
    (run,) = published(p.joint_state(end, names, [0.04, *loop.start], [0.5, 0.0, 0.0], 3.0))
    assert run.frame_id == "ilc_iteration=0"  # the finger's speed is not the arm's


def test_a_retry_waits_for_the_check_and_a_correction_drops_it(planner):
    loop = Loop(planner)
    p, robot = loop.p, planner.robot
    loop.open_gate()
    (run,) = published(p.joint_state(1.0, NAMES, loop.start, STILL, 2.0))
    t_due = 2.0 + DELAY + run.reference.duration + RETRY
    out = p.tick(t_due)
    assert reports(out, "warn")[0].values == {"iteration": 0, "retry": 1}
    assert not published(out) and p.tick(t_due + 1e3) == []  # waiting, not repeating again
    out = p.correction(correction(robot, 0))
    assert [a.iteration for a in out if isinstance(a, Plan)] == [1]
    assert p.joint_state(1e3, NAMES, loop.start, STILL, t_due + 2.0) == []  # the repeat is dropped


def test_without_the_check_references_go_out_at_once(planner):
    loop = Loop(planner, start_check=False)
    (run,) = published(loop.open_gate())
    assert run.stamp is None and run.frame_id == "ilc_iteration=0"
    assert loop.p.joint_state(1.0, NAMES, loop.end, STILL, 2.0) == []
    (again,) = published(loop.p.learner_refused(0, "no", 3.0))
    assert again.retry and again.stamp is None


def test_feedforward_none_has_no_effort_field_in_runs_and_approaches(planner):
    loop = Loop(planner, feedforward="none")
    loop.open_gate()
    (approach,) = published(loop.p.joint_state(1.0, NAMES, loop.end, STILL, 2.0))
    start = approach.stamp + approach.reference.duration
    (run,) = published(loop.p.joint_state(start, NAMES, loop.start, STILL, 3.0))
    assert approach.reference.effort is None and run.reference.effort is None


def test_without_gravity_subtracts_g_of_the_model(planner):
    robot = planner.robot
    traj = planner.plan(0, None).trajectory
    full = outgoing_reference(traj, robot, OutgoingSettings())
    bare = outgoing_reference(traj, robot, OutgoingSettings(feedforward="without_gravity"))
    g = robot.rnea(full.positions, np.zeros_like(full.positions),
                   np.zeros_like(full.positions))
    assert np.abs(g).max() > 1.0
    assert np.allclose(bare.effort, full.effort - g, atol=1e-12)
    assert np.array_equal(bare.positions, full.positions)


def test_a_reference_rate_keeps_fewer_points_ending_at_rest(planner):
    robot = planner.robot
    traj = planner.plan(0, None).trajectory
    full = outgoing_reference(traj, robot, OutgoingSettings())
    thin = outgoing_reference(traj, robot, OutgoingSettings(rate_hz=100.0, period=1e-3))
    keep = kept_samples(full.t.size, 1e-3, 100.0)
    assert thin.t.size == keep.size < full.t.size / 9
    assert np.allclose(np.diff(thin.t)[:-1], 0.01) and thin.t[-1] == full.t[-1]
    assert np.array_equal(thin.positions, full.positions[keep])
    assert np.array_equal(thin.accelerations[-1], full.accelerations[-1])
    validate_reference(thin, robot.joint_names, robot.limits)
    assert list(kept_samples(5, 1e-3, 0.0)) == [0, 1, 2, 3, 4]
    assert list(kept_samples(5, 1e-3, 500.0)) == [0, 2, 4]
    assert list(kept_samples(6, 1e-3, 500.0)) == [0, 2, 4, 5]


@pytest.mark.parametrize("params, message", [
    ({"controller.command_interface": "position"},
     "planner.feedforward must be none with controller.command_interface position"),
    ({"controller.gravity_compensation": True},
     "planner.feedforward full with controller.gravity_compensation true counts gravity twice"),
    ({"planner.feedforward": "half"}, "planner.feedforward must be one of"),
    ({"controller.command_interface": "velocity"}, "controller.command_interface must be one of"),
    ({"planner.approach_scale": 0.0}, "planner.approach_scale must be in (0, 1]"),
    ({"planner.reference_rate_hz": -1.0}, "planner.reference_rate_hz must be >= 0"),
])
def test_feedforward_and_drive_are_checked_at_load(params, message):
    with pytest.raises(ParamsError) as e:
        outgoing_settings_from_params(params)
    assert message in str(e.value)


def test_usable_drive_settings():
    s = outgoing_settings_from_params({"controller.command_interface": "position",
                                       "planner.feedforward": "none",
                                       "planner.reference_rate_hz": 100.0})
    assert (s.feedforward, s.rate_hz, s.period, s.approach_scale) == ("none", 100.0, 1e-3, 0.8)
    s = outgoing_settings_from_params({"controller.gravity_compensation": True,
                                       "planner.feedforward": "without_gravity"})
    assert s.feedforward == "without_gravity"


def test_a_refusal_is_a_learner_error_with_an_iteration():
    assert refused_run("ilc_learner: correction", True, {"iteration": "3"}) == 3
    assert refused_run("ilc_learner: correction", True, {"iteration": "-1"}) is None
    assert refused_run("ilc_learner: correction", False, {"iteration": "3"}) is None
    assert refused_run("robot_sim: run", True, {"iteration": "3"}) is None
    assert refused_run("ilc_learner: correction", True, {}) is None


def test_a_resumed_planner_starts_with_the_check_on_the_model_planned_with(planner):
    robot = planner.robot
    seen = []

    def model_of(corr):
        seen.append(corr)
        return planner.model_for(corr and corr.identified)

    p = PlannerProtocol(robot, ProtocolSettings(
        start_delay=DELAY, recovery_wait=RECOVERY, start_check=True,
        outgoing=OutgoingSettings(feedforward="without_gravity")), model_of)
    assert p.start() == [Plan(0, None)]
    held = correction(robot, 4)
    assert p.correction(held) == []  # queued behind the plan of iteration 0
    out = p.plan_finished(planner.plan(0, None), 0.01, 0.0)
    (plan,) = [a for a in out if isinstance(a, Plan)]
    assert plan == Plan(5, held)
    p.plan_finished(planner.plan(5, held.alpha), 0.01, 0.1)
    assert seen == [None, held]
    p.gate("", 0.2)
    assert not published(p.gate("", 0.2 + RECOVERY)) and p.started
    end = planner.path.q(np.array([1.0]))[0]
    (approach,) = published(p.joint_state(2.0, NAMES, end, STILL, 2.0))
    assert approach.frame_id == "ilc_approach=5"
    ref = approach.reference
    zero = np.zeros_like(ref.positions)
    full = robot.inverse_dynamics(ref.positions, ref.velocities, ref.accelerations)
    assert np.allclose(ref.effort, full - robot.rnea(ref.positions, zero, zero), atol=1e-9)

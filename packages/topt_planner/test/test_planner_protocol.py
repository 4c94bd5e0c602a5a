"""The planner's protocol without DDS: events in, actions out, with real plans of planar2."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import ParametricCorrection
from robot_path.path_correction import PathCorrection
from topt_planner.iteration_planner import IterationPlanner
from topt_planner.plan_checks import reference_problem
from topt_planner.planner import PlannerSettings, PlanResult
from topt_planner.planner_protocol import (
    MAX_BACKOFF,
    WAIT_LOG_S,
    Log,
    Persist,
    Plan,
    PlannerProtocol,
    ProtocolSettings,
    Publish,
    Report,
)

DELAY, RECOVERY, RETRY = 0.5, 1.0, 10.0


@pytest.fixture(scope="module")
def planner(planar2, planar2_path) -> IterationPlanner:
    return IterationPlanner(planar2, planar2_path, PlannerSettings(grid_intervals=100))


def alpha(robot, iteration: int, value: float = 0.3) -> ModelCorrection:
    return ModelCorrection(PathCorrection(np.linspace(0, 1, 11), np.full((11, robot.dof), value),
                                          robot.joint_names, iteration))


def identified(robot, iteration: int, mass: float = 0.5) -> ParametricCorrection:
    n = robot.dof
    return ParametricCorrection(robot.joint_names, "tool0",
                                np.array([mass, 0, 0, 0, 5e-4, 0, 5e-4, 0, 0, 5e-4]),
                                np.full(n, 0.1), np.full(n, 0.05), np.zeros(n), iteration)


def kinds(actions) -> list[str]:
    return [type(a).__name__ for a in actions]


def texts(actions, level: str | None = None) -> list[str]:
    return [a.text for a in actions if isinstance(a, Log) and level in (None, a.level)]


def errors(actions) -> list[str]:
    return [a.message for a in actions if isinstance(a, Report) and a.level == "error"]


class Loop:
    """A protocol and the planner its Plan actions run on (synchronously)."""

    def __init__(self, planner: IterationPlanner, **settings) -> None:
        self.planner = planner
        self.p = PlannerProtocol(planner.robot, ProtocolSettings(
            start_delay=DELAY, recovery_wait=RECOVERY, retry_timeout=RETRY,
            report_values={"grid_intervals": 100}, **settings))

    def run(self, plan: Plan, now: float) -> list:
        """The plan's result, handed back as the node's worker does."""
        c = plan.correction
        result = self.planner.plan(plan.iteration, c and c.alpha, c and c.identified)
        return self.p.plan_finished(result, 0.01, now)

    def started(self, now: float = 0.0) -> list:
        """Start, plan iteration 0 and open the gate: the actions of the first reference."""
        (plan,) = self.p.start()
        assert plan == Plan(0, None)
        self.run(plan, now)
        assert self.p.gate("", now) == []
        return self.p.gate("", now + RECOVERY)

    def plans(self, actions) -> list[Plan]:
        return [a for a in actions if isinstance(a, Plan)]


def test_the_gate_waits_for_what_is_missing_then_the_recovery_wait(planner):
    loop = Loop(planner)
    p = loop.p
    (plan,) = p.start()
    assert p.planning == 0
    assert p.gate("subscribers 1 more", 0.0) == []  # the first waiting tick logs nothing yet
    out = p.gate("subscribers 1 more", WAIT_LOG_S)
    assert texts(out) == ["iteration 0: waiting 5 s for subscribers 1 more"]
    assert p.gate("/clock", WAIT_LOG_S + 1.0) == []  # every WAIT_LOG_S s only
    # nothing missing, but the plan is still running: the gate waits for it
    assert p.gate("", 10.0) == []
    assert not any(isinstance(a, Publish) for a in p.gate("", 10.0 + RECOVERY))
    loop.run(plan, 11.0)
    assert not p.started
    # a missing subscriber again restarts the recovery wait
    p.gate("subscribers topt_learner", 11.5)
    assert p.gate("", 12.0) == [] and p.gate("", 12.0 + RECOVERY - 0.01) == []
    out = p.gate("", 12.0 + RECOVERY)
    assert kinds(out) == ["Report", "Publish", "Log"] and p.started
    report, publish = out[0], out[1]
    assert report.level == "ok" and report.message == "solved"
    assert report.values["iteration"] == 0 and report.values["grid_intervals"] == 100
    assert report.values["duration_s"] == publish.result.duration > 0
    assert publish.iteration == 0 and not publish.retry and publish.result.ok
    assert p.gate("", 20.0) == []  # once started the gate is done


def test_an_unanswered_reference_is_repeated_with_backoff(planner):
    loop = Loop(planner)
    out = loop.started(now=0.0)
    t_end = DELAY + out[1].result.trajectory.t[-1]  # expected end, wall s after publishing
    p = loop.p
    now = RECOVERY
    assert p.tick(now + t_end + RETRY - 0.01) == []
    waits = []
    for retry in range(1, 7):
        wait = RETRY * min(2 ** (retry - 1), MAX_BACKOFF)
        waits.append(wait)
        assert p.tick(now + t_end + wait - 0.01) == []
        now = now + t_end + wait
        out = p.tick(now)
        assert kinds(out) == ["Report", "Publish", "Log"]
        warn = out[0]
        assert warn.level == "warn" and warn.values == {"iteration": 0, "retry": retry}
        assert f"no model correction {wait:g} s after" in warn.message
        assert f"publishing its reference again (retry {retry})" in warn.message
        assert out[1].iteration == 0 and out[1].retry
    assert waits == [10, 20, 40, 80, 160, 160]
    # the correction comes: the deadline is dropped while the next iteration is planned
    corr = alpha(planner.robot, 0)
    (plan,) = loop.plans(p.correction(corr))
    assert plan == Plan(1, corr) and p.tick(now + 1e6) == []
    out = loop.run(plan, now)
    assert kinds(out) == ["Report", "Persist", "Publish", "Log"]
    assert out[1] == Persist(corr) and out[2].iteration == 1 and p.iteration == 1
    assert p.planned_from == corr
    # a new iteration starts the backoff from 1x again
    t_end = DELAY + out[2].result.trajectory.t[-1]
    assert p.tick(now + t_end + RETRY - 0.01) == [] and p.tick(now + t_end + RETRY)
    assert p.retries == 7


def test_corrections_of_other_iterations_and_during_a_plan(planner):
    loop = Loop(planner)
    loop.started()
    p, robot = loop.p, planner.robot
    out = p.correction(alpha(robot, 5))
    assert errors(out) == ["rejected model correction: it is tied to iteration 5, but the last "
                           "reference published is iteration 0"]
    assert out[-1].values == {"iteration": 0}
    (plan,) = loop.plans(p.correction(alpha(robot, 0)))
    out = p.correction(alpha(robot, 0, 0.2))  # while iteration 1 is planned
    assert texts(out, "warn") == ["ignoring correction from iteration 0: iteration 1 is being "
                                  "planned"] and not loop.plans(out)
    loop.run(plan, 3.0)
    out = p.correction(alpha(robot, 0, 0.2))
    assert texts(out, "warn") == ["ignoring correction from iteration 0: iteration 1 is already "
                                  "planned"] and not loop.plans(out)
    assert p.iteration == 1


def test_a_failed_plan_does_not_consume_the_iteration(planner):
    loop = Loop(planner)
    loop.started()
    p, robot = loop.p, planner.robot
    # alpha at 90 % of the limits, its sign alternating along s: infeasible
    sign = np.where(np.arange(11) % 2, 1.0, -1.0)[:, None]
    hard = ModelCorrection(PathCorrection(np.linspace(0, 1, 11),
                                          0.9 * robot.limits.effort * sign, robot.joint_names, 0))
    (plan,) = loop.plans(p.correction(hard))
    out = loop.run(plan, 3.0)
    (message,) = errors(out)
    assert message.startswith("iteration 1: planning infeasible: infeasible at s=")
    assert kinds(out) == ["Report"] and p.iteration == 0 and p.planned_from is None
    (plan,) = loop.plans(p.correction(alpha(robot, 0)))
    out = p.plan_finished(RuntimeError("solver crashed"), 0.5, 5.0)
    assert errors(out) == ["iteration 1: planning failed: RuntimeError: solver crashed"]
    assert p.iteration == 0 and p.planning is None
    (plan,) = loop.plans(p.correction(alpha(robot, 0)))  # the retry's correction
    assert kinds(loop.run(plan, 7.0)) == ["Report", "Persist", "Publish", "Log"]
    with pytest.raises(RuntimeError, match="without a plan in flight"):
        p.plan_finished(RuntimeError("again"), 0.1, 8.0)


def test_no_iteration_at_or_beyond_max_iterations(planner):
    loop = Loop(planner, max_iterations=2)
    out = loop.started()
    p, robot = loop.p, planner.robot
    t_end = DELAY + out[1].result.trajectory.t[-1]
    loop.run(loop.plans(p.correction(alpha(robot, 0)))[0], 2.0)
    out = p.correction(alpha(robot, 1))
    assert texts(out) == ["correction 1 received: iteration limit planner.max_iterations = 2 "
                          "reached"] and not loop.plans(out)
    assert p.tick(3.0 + t_end + 1e6) == []  # the last run was learned: nothing repeated


def test_resume_from_a_held_correction_before_the_first_reference(planner):
    loop = Loop(planner)
    p, robot = loop.p, planner.robot
    (first,) = p.start()
    held = alpha(robot, 6)
    assert p.correction(held) == []  # queued behind the plan of iteration 0
    (plan,) = loop.plans(loop.run(first, 0.1))
    assert plan == Plan(7, held)
    # the same correction again (state file and topic both hold it): planned once
    out = p.correction(held)
    assert texts(out, "warn") == ["ignoring correction from iteration 6: iteration 7 is already "
                                  "planned"]
    out = loop.run(plan, 0.3)
    assert texts(out) == ["resuming after iteration 6"] and out[1] == Persist(held)
    assert p.iteration == 7 and not p.started
    out = p.correction(held)
    assert texts(out, "warn") == ["ignoring correction from iteration 6: iteration 7 is already "
                                  "planned"]
    p.gate("", 0.5)
    out = p.gate("", 0.5 + RECOVERY)
    publish = next(a for a in out if isinstance(a, Publish))
    assert publish.iteration == 7 and p.started
    # the loop goes on from there
    (plan,) = loop.plans(p.correction(alpha(robot, 7)))
    assert plan.iteration == 8


def test_a_resume_whose_plan_fails_is_reported_at_the_gate(planner):
    loop = Loop(planner)
    p, robot = loop.p, planner.robot
    loop.run(p.start()[0], 0.0)
    sign = np.where(np.arange(11) % 2, 1.0, -1.0)[:, None]
    hard = ModelCorrection(PathCorrection(np.linspace(0, 1, 11),
                                          0.9 * robot.limits.effort * sign, robot.joint_names, 3))
    (plan,) = loop.plans(p.correction(hard))
    out = loop.run(plan, 0.2)
    assert texts(out) == ["resuming after iteration 3"] and p.iteration == 3
    assert not any(isinstance(a, Persist) for a in out)
    p.gate("", 0.3)
    out = p.gate("", 0.3 + RECOVERY)
    assert p.started and not any(isinstance(a, Publish) for a in out)
    (message,) = errors(out)
    assert message.startswith("iteration 4: planning infeasible")
    (plan,) = loop.plans(p.correction(alpha(robot, 3)))  # its retry's correction
    assert plan.iteration == 4


def test_unusable_corrections_are_refused_and_never_planned_with(planner):
    loop = Loop(planner)
    loop.started()
    p, robot = loop.p, planner.robot
    too_big = alpha(robot, 0, value=1.5 * float(robot.limits.effort.max()))
    nan = alpha(robot, 0)
    nan.alpha.alpha[2, 1] = np.nan  # arrays of a frozen correction can still be written
    other = ModelCorrection(PathCorrection(np.linspace(0, 1, 3), np.zeros((3, 2)), ("a", "b"), 0))
    for corr, expected in (
            (too_big, f"|alpha| of joint '{robot.joint_names[1]}' at s = 0.0000 is "),
            (nan, f"alpha of joint '{robot.joint_names[1]}' at path sample 2 is not finite"),
            (other, "alpha joints ['a', 'b'] do not match the robot's")):
        out = p.correction(corr)
        assert not loop.plans(out), expected
        (message,) = errors(out)
        assert message.startswith("rejected model correction: ") and expected in message
    assert "above its effort limit" in errors(p.correction(too_big))[0]
    assert errors(p.refuse("model correction", "holds 3 values")) == [
        "rejected model correction: holds 3 values"]
    out = p.error("cannot write planner.state_file x: disk full")
    assert errors(out) == ["cannot write planner.state_file x: disk full"]
    assert out[-1].values == {"iteration": 0} and p.iteration == 0


def test_hybrid_mode_plans_only_with_the_identification(planner):
    loop = Loop(planner, hybrid=True)
    loop.started()
    p, robot = loop.p, planner.robot
    out = p.correction(alpha(robot, 0))
    assert errors(out) == ["rejected model correction: hybrid mode needs the identified "
                           "parameters of run 0"] and not loop.plans(out)
    step = ModelCorrection(alpha(robot, 0).alpha, identified(robot, 0))
    (plan,) = loop.plans(p.correction(step))
    assert plan == Plan(1, step)
    out = loop.run(plan, 3.0)
    assert out[1] == Persist(step) and p.planned_from.identified.iteration == 0
    nan = ModelCorrection(alpha(robot, 1).alpha, identified(robot, 1))
    nan.identified.coulomb[0] = np.inf
    assert errors(p.correction(nan)) == ["rejected model correction: identified parameters "
                                              "are not finite"]


def test_alpha_mode_ignores_an_identification(planner):
    loop = Loop(planner)
    loop.started()
    p, robot = loop.p, planner.robot
    step = ModelCorrection(alpha(robot, 0).alpha, identified(robot, 0))
    out = p.correction(step)
    assert texts(out, "warn") == ["ignoring identified parameters: learner.mode is not hybrid"]
    (plan,) = loop.plans(out)
    assert plan.correction == ModelCorrection(step.alpha)


def test_a_reference_outside_the_contract_is_refused(planner):
    robot = planner.robot
    traj = planner.plan(1, None).trajectory
    assert reference_problem(traj, robot) == ""
    outside = replace(traj, q=traj.q.copy())
    outside.q[5, 1] = robot.limits.upper[1] + 0.1
    assert reference_problem(outside, robot).startswith(
        f"position of point 5 joint '{robot.joint_names[1]}' = ")
    moving = replace(traj, qd=traj.qd.copy())
    moving.qd[-1, 0] = 0.5
    assert reference_problem(moving, robot).startswith("last point is not at rest")
    nan = replace(traj, effort=traj.effort.copy())
    nan.effort[3, 0] = np.nan
    assert "effort of point 3" in reference_problem(nan, robot)


def test_the_iteration_planner_does_not_plan_with_alpha_beyond_the_limits(planner):
    big = alpha(planner.robot, 0, value=1e3)
    result = planner.plan(1, big.alpha)
    assert not result.ok and result.status == "invalid_input" and result.trajectory is None
    assert result.message.startswith("rejected model correction: |alpha| of joint ")
    assert "above its effort limit" in result.message


def test_a_failed_plan_result_is_reported_with_its_status(planner):
    loop = Loop(planner)
    p = loop.p
    p.start()
    p.plan_finished(PlanResult(False, "infeasible", "no feasible path velocity"), 0.1, 0.0)
    p.gate("", 0.0)
    out = p.gate("", RECOVERY)
    assert errors(out) == ["iteration 0: planning infeasible: no feasible path velocity"]
    assert p.started and not any(isinstance(a, Publish) for a in out)

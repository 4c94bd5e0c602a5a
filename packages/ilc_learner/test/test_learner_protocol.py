"""The learner's protocol on its own (no DDS): events in, actions out, for every path it has.

Runs are synthesized from the planar2 model (conftest) with a planted mismatch, 1 kHz samples
with 0.2 s at rest before and after the motion; the real learner learns from them. Joint states
also come as a driver publishes them (another order, extra joints, effort in its own unit),
approach moves are interleaved, and runs that did not run (held, lagging) are refused.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ilc_learner.correction import CorrectionWeights
from ilc_learner.identification import ParametricIdentifier
from ilc_learner.learner import ModelCorrectionLearner
from ilc_learner.learner_protocol import (
    REST_SPEED,
    LearnerProtocol,
    Log,
    Persist,
    Publish,
    Report,
)
from ilc_learner.run_assembly import assemble_run, select_run_samples
from ilc_ros_common.diagnostics_contract import ITERATION_KEY
from ilc_ros_common.run_identity import approach_tag, iteration_tag
from ilc_ros_common.speedups.profile import PROFILE, WALL_LEARN_KEY
from robot_path.params import ParamsError
from robot_path.path_correction import PathCorrection

DT = 1e-3
TIMEOUT = 5.0
POST_ROLL = 0.2
START = 10.0


def mismatch(s: np.ndarray) -> np.ndarray:
    return np.column_stack([1.0 + 2.0 * np.sin(2 * np.pi * s), -0.5 + np.cos(np.pi * s)])


@pytest.fixture(scope="module")
def synthetic(make_run):
    return make_run(mismatch=mismatch, tau_noise=0.01, seed=3)


def make_learner(robot, path, hybrid: bool = False) -> ModelCorrectionLearner:
    identifier = ParametricIdentifier(robot, "link2", 1e-4) if hybrid else None
    return ModelCorrectionLearner(robot, path, CorrectionWeights(0.0, 0.5, 10.0), 20.0, 201,
                                  identifier=identifier)


@pytest.fixture
def make_protocol(robot, path):
    def factory(hybrid: bool = False, **kw) -> LearnerProtocol:
        args = {"run_timeout": TIMEOUT, "buffer_seconds": 20.0, "post_roll": POST_ROLL} | kw
        return LearnerProtocol(make_learner(robot, path, hybrid), DT, **args)
    return factory


def samples(run, start: float, keep=None) -> list:
    """The run's joint states stamped ``start + t`` (``keep(k, t)`` selects)."""
    return [(start + float(run.t[k]), run.q_m[k].tolist(), run.qd_m[k].tolist(),
             run.tau_m[k].tolist())
            for k in range(run.t.size) if keep is None or keep(k, run.t[k])]


def of(actions: list, kind: type) -> list:
    return [a for a in actions if isinstance(a, kind)]


def reports(actions: list, level: str) -> list[Report]:
    return [a for a in of(actions, Report) if a.level == level]


def offline_alpha(robot, path, synthetic, start: float = START, previous=None,
                  iteration: int = 0) -> np.ndarray:
    """What the pure learner learns from the same samples as the protocol selects."""
    ref = synthetic.reference
    rows = select_run_samples(samples(synthetic.run, start), start, ref.duration, POST_ROLL, DT)
    run = assemble_run(rows, robot.joint_names, start, ref.duration)
    return make_learner(robot, path).learn(run, ref, previous, iteration).correction.alpha


def run_once(proto: LearnerProtocol, synthetic, start: float = START, tag: int | None = 0,
             now: float = 0.0) -> list:
    frame = "" if tag is None else iteration_tag(tag)
    out = proto.reference(synthetic.reference, start, frame, now)
    return out + proto.joint_states(samples(synthetic.run, start))


def test_a_run_is_learned_once_its_post_roll_is_in(make_protocol, robot, path, synthetic):
    proto = make_protocol()
    ref = synthetic.reference
    assert proto.reference(ref, START, iteration_tag(0), 0.0) == []
    assert proto.pending is not None and proto.pending.iteration == 0
    assert proto.pending.deadline == pytest.approx(ref.duration + POST_ROLL + TIMEOUT)
    rows = samples(synthetic.run, START)
    end = START + ref.duration + POST_ROLL - 0.5 * DT
    before = [r for r in rows if r[0] < end]
    assert proto.joint_states(before) == []  # the post-roll is not in yet
    actions = proto.joint_states(rows[len(before):])
    assert [type(a) for a in actions] == [Persist, Report, Publish, Log]
    persist, report, publish, log = actions
    assert persist.correction is publish.correction and persist.equations is None
    assert publish.stamp == rows[-1][0]  # learned when the newest joint state came
    corr = publish.correction
    assert corr.iteration == 0 and corr.identified is None
    np.testing.assert_allclose(corr.alpha.alpha, offline_alpha(robot, path, synthetic),
                               rtol=0, atol=1e-12)
    assert report.level == "ok" and report.message == "learned"
    assert report.values[ITERATION_KEY] == 0 and WALL_LEARN_KEY not in report.values
    assert report.stamp == pytest.approx(START + ref.duration)
    assert log.level == "info" and log.text.startswith("iteration 0: learned alpha from ")
    assert proto.pending is None and proto.previous is corr.alpha


def test_a_reference_after_its_samples_finds_them_in_the_buffer(make_protocol, robot, path,
                                                                synthetic):
    proto = make_protocol()
    assert proto.joint_states(samples(synthetic.run, START)) == []  # no reference: unclaimed
    actions = proto.reference(synthetic.reference, START, iteration_tag(0), 0.0)
    [publish] = of(actions, Publish)
    np.testing.assert_allclose(publish.correction.alpha.alpha,
                               offline_alpha(robot, path, synthetic), rtol=0, atol=1e-12)
    assert not reports(actions, "warn")  # its own motion, not a lost reference's


def test_a_run_with_a_gap_is_refused_and_the_next_one_learned(make_protocol, synthetic):
    proto = make_protocol()
    proto.reference(synthetic.reference, START, iteration_tag(0), 0.0)
    actions = proto.joint_states(samples(synthetic.run, START,
                                         keep=lambda k, t: not 600 <= k < 605))
    [error] = reports(actions, "error")
    assert error.message.startswith("iteration 0: refusing to learn: gap in the run after ")
    assert "about 5 sample(s) missing" in error.message
    assert error.values == {ITERATION_KEY: 0}
    assert not of(actions, Log)  # the node logs the report
    assert not of(actions, Publish) and not of(actions, Persist)
    assert proto.pending is None and proto.previous is None
    assert of(run_once(proto, synthetic, START + 10.0), Publish)


def test_a_post_roll_cut_short_is_refused(make_protocol, synthetic):
    proto = make_protocol()
    d = synthetic.reference.duration
    actions = proto.reference(synthetic.reference, START, iteration_tag(0), 0.0)
    actions += proto.joint_states(samples(synthetic.run, START,
                                          keep=lambda k, t: not d + 0.05 < t < d + 0.15))
    [error] = reports(actions, "error")
    assert "refusing to learn: post-roll cut short" in error.message


def test_an_incomplete_run_is_refused_on_its_deadline(make_protocol, synthetic):
    proto = make_protocol()
    d = synthetic.reference.duration
    proto.reference(synthetic.reference, START, iteration_tag(0), 100.0)
    assert proto.joint_states(samples(synthetic.run, START, keep=lambda k, t: t < 0.6 * d)) == []
    deadline = 100.0 + d + POST_ROLL + TIMEOUT
    assert proto.tick(deadline) == []  # not yet
    actions = proto.tick(deadline + 0.1)
    [error] = reports(actions, "error")
    last = START + max(t for t in synthetic.run.t if t < 0.6 * d)
    assert error.message == (f"iteration 0: refusing to learn: incomplete run: joint_states end "
                             f"at {last:.3f} s, the reference ends at {START + d:.3f} s")
    assert proto.pending is None and proto.tick(deadline + 1.0) == []


def test_a_run_without_its_post_roll_is_learned_on_its_deadline(make_protocol, synthetic):
    proto = make_protocol()
    d = synthetic.reference.duration
    proto.reference(synthetic.reference, START, iteration_tag(0), 0.0)
    assert proto.joint_states(samples(synthetic.run, START, keep=lambda k, t: t <= d + 5e-4)) \
        == []
    actions = proto.tick(d + POST_ROLL + TIMEOUT + 0.1)
    [publish] = of(actions, Publish)
    assert publish.correction.iteration == 0 and not reports(actions, "error")


def test_a_reference_without_joint_states_is_reported_unmatched(make_protocol, synthetic):
    proto = make_protocol()
    proto.joint_states(samples(synthetic.run, 1.0, keep=lambda k, t: t < 0.1))  # older ones
    proto.reference(synthetic.reference, START, iteration_tag(4), 0.0)
    d = synthetic.reference.duration
    [error] = reports(proto.tick(d + POST_ROLL + TIMEOUT + 0.1), "error")
    assert error.message == (f"iteration 4: refusing to learn: reference not matched with "
                             f"joint_states: none stamped from {START:.3f} s to "
                             f"{START + d:.3f} s within learner.run_timeout (newest at "
                             f"{1.0 + 0.099:.3f} s)")
    assert error.values == {ITERATION_KEY: 4}


def test_a_new_reference_replaces_the_pending_run(make_protocol, synthetic):
    proto = make_protocol()
    proto.reference(synthetic.reference, START, iteration_tag(0), 0.0)
    proto.joint_states(samples(synthetic.run, START, keep=lambda k, t: t < 0.3))
    actions = proto.reference(synthetic.reference, START + 5.0, iteration_tag(0), 1.0)
    assert actions == [Log("warn", "iteration 0: run replaced by a new reference (iteration 0) "
                                   "before it completed")]  # a retry: its samples had come
    assert proto.pending.start == START + 5.0
    # replaced before any joint state of its window: a reference never matched
    actions = proto.reference(synthetic.reference, START + 10.0, iteration_tag(1), 2.0)
    [warn] = reports(actions, "warn")
    assert warn.message == ("iteration 0: run replaced by a new reference (iteration 1) before "
                            "it completed: reference not matched with joint_states, none "
                            f"stamped from {START + 5.0:.3f} s arrived")
    assert warn.values == {ITERATION_KEY: 0}
    assert of(proto.joint_states(samples(synthetic.run, START + 10.0)), Publish)[0] \
        .correction.iteration == 1


def test_a_repeated_run_is_published_again_not_learned(make_protocol, robot, path, synthetic):
    proto = make_protocol()
    [first] = of(run_once(proto, synthetic), Publish)
    proto.reference(synthetic.reference, START + 30.0, iteration_tag(1), 0.0)  # run 1 pending
    actions = run_once(proto, synthetic, START + 20.0, tag=0)  # a second try of 0, whole
    assert [type(a) for a in actions] == [Publish, Report]
    assert actions[0] is first  # the same correction and stamp
    assert actions[1] == Report("warn", "iteration 0: repeated run not learned: iteration 0 was "
                                "learned already; its correction is published again",
                                {ITERATION_KEY: 0}, actions[1].stamp)
    assert proto.pending is not None and proto.pending.iteration == 1  # still waits for run 1
    [second] = of(proto.joint_states(samples(synthetic.run, START + 30.0)), Publish)
    assert second.correction.iteration == 1
    np.testing.assert_allclose(
        second.correction.alpha.alpha,
        offline_alpha(robot, path, synthetic, START + 30.0, first.correction.alpha, 1),
        rtol=0, atol=1e-12)  # learned from alpha 0
    # a try of an older iteration (a planner that went back) is learned; the newest stays
    actions = run_once(proto, synthetic, START + 40.0, tag=0)
    assert of(actions, Publish)[0].correction.iteration == 0 and not reports(actions, "warn")
    assert proto.previous.iteration == 1
    assert proto.previous_for(1).iteration == 0 and proto.previous_for(0) is None


def test_an_untagged_reference_is_the_iteration_after_the_newest_correction(make_protocol,
                                                                              synthetic):
    proto = make_protocol()
    assert of(run_once(proto, synthetic, tag=None), Publish)[0].correction.iteration == 0
    assert of(run_once(proto, synthetic, START + 10.0, tag=None), Publish)[0] \
        .correction.iteration == 1


@pytest.mark.parametrize(("start", "problem", "why"), [
    (START, "trajectory has no points", "unusable reference: trajectory has no points"),
    (0.0, "", "reference has header.stamp 0 (start on receipt): the run's start time cannot be "
              "told from joint_states"),
])
def test_unusable_references_are_refused(make_protocol, synthetic, start, problem, why):
    proto = make_protocol()
    ref = None if problem else synthetic.reference
    actions = proto.reference(ref, start, iteration_tag(2), 0.0, problem)
    assert [type(a) for a in actions] == [Report]
    assert actions[0].level == "error"
    assert actions[0].message == f"iteration 2: refusing to learn: {why}"
    assert proto.pending is None


def test_a_reference_longer_than_the_buffer_is_refused(make_protocol, synthetic):
    proto = make_protocol(buffer_seconds=1.0)
    [error] = reports(proto.reference(synthetic.reference, START, "", 0.0), "error")
    assert error.message == (f"iteration 0: refusing to learn: reference lasts "
                             f"{synthetic.reference.duration:.3f} s, longer than the joint-state "
                             "history learner.buffer_seconds = 1 s")


def test_a_buffer_of_too_few_samples_is_a_parameter_error(make_protocol):
    with pytest.raises(ParamsError, match=r"learner.buffer_seconds = 0.05 s holds fewer than "
                                          r"100 joint states at 1000 Hz"):
        make_protocol(buffer_seconds=0.05)


def test_joint_states_without_the_models_joints_are_reported_once_and_ignored(make_protocol):
    proto = make_protocol()
    rest = (0.0, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    [error] = reports(proto.driver_joint_states(["a", "b"], [rest]), "error")
    assert error.message == ("ignoring joint_states: joint states lack the model's joints "
                             "['joint1', 'joint2'] (they name ['a', 'b'])")
    assert error.values == {ITERATION_KEY: -1}
    assert proto.driver_joint_states(["joint1", "a"], [rest]) == [] and not proto.buffer


def test_driver_joint_states_of_another_size_are_reported_once_and_ignored(make_protocol):
    proto = make_protocol()
    names = ["joint2", "finger", "joint1"]
    empty_effort = (1.0, [0.0] * 3, [0.0] * 3, [])  # a drive without an effort interface
    [error] = reports(proto.driver_joint_states(names, [empty_effort]), "error")
    assert error.message == ("ignoring joint_states: 3 names, 3/3/0 position/velocity/effort "
                             "values")
    assert proto.driver_joint_states(names, [(2.0, [0.0], [0.0] * 3, [0.0] * 3)]) == []
    assert not proto.buffer
    proto.driver_joint_states(names, [(3.0, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0])])
    [(t, q, qd, tau)] = proto.buffer
    assert t == 3.0 and list(q) == [3.0, 1.0] and list(qd) == [6.0, 4.0] and list(tau) == [9.0, 7.0]


def test_joint_states_that_go_back_in_time_drop_the_newer_ones(make_protocol):
    proto = make_protocol()
    rest = ([0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    proto.joint_states([(t, *rest) for t in (1.0, 2.0, 3.0, 4.0)])
    proto.joint_states([(2.5, *rest)])  # a restarted simulator
    assert [r[0] for r in proto.buffer] == [1.0, 2.0, 2.5]


def test_corrections_seen_on_the_topic_are_adopted(make_protocol, robot, path, synthetic):
    proto = make_protocol()
    grid = np.linspace(0.0, 1.0, 11)
    seen = PathCorrection(grid, np.full((11, 2), 0.3), robot.joint_names, 3)
    assert proto.correction_seen(seen) == [
        Log("info", "resuming after iteration 3 (correction from ilc/model_correction)")]
    assert proto.correction_seen(seen) == []  # known already
    other = PathCorrection(grid, np.zeros((11, 2)), ("a", "b"), 5)
    assert proto.correction_seen(other) == [] and proto.last_iteration == 3
    older = dataclasses.replace(seen, iteration=1)
    assert proto.correction_seen(older) == [] and proto.previous is seen  # kept, not newest
    # untagged: iteration 4, learned from the correction seen (not published by us: no repeat)
    [publish] = of(run_once(proto, synthetic, tag=None), Publish)
    assert publish.correction.iteration == 4
    np.testing.assert_allclose(publish.correction.alpha.alpha,
                               offline_alpha(robot, path, synthetic, previous=seen, iteration=4),
                               rtol=0, atol=1e-12)
    assert proto.previous_for(3) is older


def test_resume_publishes_the_stored_correction_again(make_protocol, robot, synthetic):
    proto = make_protocol()
    stored = PathCorrection(np.linspace(0.0, 1.0, 11), np.full((11, 2), 0.7), robot.joint_names,
                            2)
    actions = proto.resume(stored, "/tmp/learner.state")
    assert actions == [Log("info", "resuming after iteration 2 (correction from "
                                   "/tmp/learner.state)"), Publish(actions[1].correction, 0.0)]
    assert actions[1].correction.alpha is stored and actions[1].correction.identified is None
    # its iteration again (a restarted planner's resume): published again, not learned
    again = run_once(proto, synthetic, tag=2)
    assert of(again, Publish)[0] is actions[1]
    assert reports(again, "warn")[0].message.startswith("iteration 2: repeated run not learned")


def test_hybrid_learns_the_identification_and_resumes_from_its_equations(make_protocol, robot,
                                                                        synthetic):
    proto = make_protocol(hybrid=True)
    actions = run_once(proto, synthetic)
    [persist], [publish] = of(actions, Persist), of(actions, Publish)
    corr = publish.correction
    assert corr.identified is not None and corr.identified.iteration == 0
    assert persist.equations is not None and persist.equations.iteration == 0
    assert any(k.startswith("id.") for k in of(actions, Report)[0].values)
    # a restarted learner with the stored equations: the same identification published again
    restarted = make_protocol(hybrid=True)
    actions = restarted.resume(corr.alpha, "state", persist.equations)
    assert [a.text for a in of(actions, Log)][1].startswith(
        "resuming the identification after iteration 0")
    [again] = of(actions, Publish)
    np.testing.assert_allclose(again.correction.identified.vector(), corr.identified.vector(),
                               rtol=0, atol=1e-12)
    assert reports(run_once(restarted, synthetic, tag=0), "warn")  # held whole: a repeat
    # without them: the identification starts over, the correction is published alone and a
    # try of its iteration is learned (the planner needs the identification of it too)
    lost = make_protocol(hybrid=True)
    actions = lost.resume(corr.alpha, "state", None, "state holds no normal equations")
    [error] = reports(actions, "error")
    assert error.message == ("hybrid identification starts over from the next run: "
                             "state holds no normal equations")
    assert of(actions, Publish)[0].correction.identified is None
    relearned = run_once(lost, synthetic, tag=0)
    assert of(relearned, Publish)[0].correction.identified is not None
    assert not reports(relearned, "warn")


def test_a_node_error_is_reported_for_no_iteration(make_protocol):
    assert make_protocol().error("cannot write learner.state_file x: disk full") == [
        Report("error", "cannot write learner.state_file x: disk full", {ITERATION_KEY: -1},
               0.0)]


def test_motion_without_a_reference_is_reported_once(make_protocol, synthetic):
    proto = make_protocol()
    run_once(proto, synthetic)
    d = synthetic.reference.duration
    rest = synthetic.run.q_m[-1].tolist()
    idle = [(START + d + 0.3 + 0.02 * k, rest, [0.0, 0.0], [0.0, 0.0]) for k in range(500)]
    assert proto.joint_states(idle) == []  # at rest for 10 s: the robot waits, nothing to say
    later = START + 20.0
    actions = proto.joint_states(samples(synthetic.run, later))  # a run whose reference is lost
    actions += proto.joint_states([(later + d + 0.5 + 0.02 * k, rest, [0.0, 0.0], [0.0, 0.0])
                                   for k in range(50)])
    [warn] = reports(actions, "warn")
    assert warn.message.startswith("joint_states without a reference: the robot moves in those "
                                   f"stamped from {later - 0.2:.3f} s to ")
    assert warn.message.endswith(f"longer than a run ({d:.3f} s + learner.post_roll); was its "
                                 "reference lost?")
    assert warn.values == {ITERATION_KEY: -1}
    assert len(of(actions, Report)) == 1 and not of(actions, Log)  # reported once


def move_then_rest(proto: LearnerProtocol, synthetic) -> np.ndarray:
    """Feed a run's joint states from START before any reference, then the arm at rest for about
    1 s after them; return the rest samples' stamps (s)."""
    assert proto.joint_states(samples(synthetic.run, START)) == []  # no duration known yet
    rest = synthetic.run.q_m[-1].tolist()
    t_idle = START + synthetic.reference.duration + 0.2 + 0.02 * np.arange(1, 50)
    assert proto.joint_states([(t, rest, [0.0, 0.0], [0.0, 0.0]) for t in t_idle]) == []
    return t_idle


def test_motion_before_the_first_reference_is_reported_when_it_arrives(make_protocol, synthetic):
    proto = make_protocol()
    d = synthetic.reference.duration
    t_idle = move_then_rest(proto, synthetic)
    later = START + 2 * d + 1.0
    actions = run_once(proto, synthetic, later, tag=1)
    [warn] = reports(actions, "warn")
    assert f"stamped from {START:.1f}" in warn.message  # where the motion starts
    assert f" s to {t_idle[-1]:.3f} s, longer than a run" in warn.message
    assert of(actions, Publish)[0].correction.iteration == 1  # its own run is learned


def test_slow_drift_and_a_short_settling_are_not_motion(make_protocol, synthetic):
    proto = make_protocol()
    run_once(proto, synthetic)
    q = synthetic.run.q_m[-1]
    t0 = START + synthetic.reference.duration + 0.3
    drift = [(t0 + 0.01 * k, (q + 0.5 * REST_SPEED * 0.01 * k).tolist(), [0.0, 0.0],
              [0.0, 0.0]) for k in range(1000)]
    assert proto.joint_states(drift) == []


def test_the_learning_time_is_a_profile_figure(make_protocol, synthetic):
    PROFILE.take()
    PROFILE.enabled = True
    try:
        actions = run_once(make_protocol(), synthetic)
        figures = PROFILE.take()
    finally:
        PROFILE.enabled = False
    assert of(actions, Publish) and figures[WALL_LEARN_KEY] > 0
    assert WALL_LEARN_KEY not in of(actions, Report)[0].values


# -- joint states as drivers publish them -----------------------------------------------------
DRIVER_NAMES = ("joint2", "finger_b", "joint1", "finger_a")  # another order, two extra joints
SCALE = (2.0, 0.5)  # N m per published unit of joint1, joint2 (powers of 2: exact both ways)


def driver_samples(run, start: float, scale=SCALE, keep=None) -> list:
    """The run's joint states as a driver publishes them: :data:`DRIVER_NAMES`, the fingers at
    fixed positions, effort in its unit (N m / ``scale``)."""
    out = []
    for t, q, qd, tau in samples(run, start, keep):
        e = [tau[0] / scale[0], tau[1] / scale[1]]
        out.append((t, [q[1], 0.01, q[0], 0.02], [qd[1], 0.0, qd[0], 0.0],
                    [e[1], 0.3, e[0], -0.3]))
    return out


def test_driver_order_extra_joints_and_effort_scale_learn_the_model_order_correction(
        make_protocol, synthetic):
    [model] = of(run_once(make_protocol(), synthetic), Publish)
    proto = make_protocol(effort_scale=list(SCALE))
    assert proto.reference(synthetic.reference, START, iteration_tag(0), 0.0) == []
    actions = proto.driver_joint_states(DRIVER_NAMES, driver_samples(synthetic.run, START))
    [driver] = of(actions, Publish)
    assert not reports(actions, "error")
    np.testing.assert_array_equal(driver.correction.alpha.alpha, model.correction.alpha.alpha)
    assert driver.correction.alpha.joint_names == model.correction.alpha.joint_names


def test_the_effort_scale_applies_to_joint_states_in_the_models_order(make_protocol,
                                                                      synthetic):
    [model] = of(run_once(make_protocol(), synthetic), Publish)
    proto = make_protocol(effort_scale=list(SCALE))
    proto.reference(synthetic.reference, START, iteration_tag(0), 0.0)
    published = [(t, q, qd, [tau[0] / SCALE[0], tau[1] / SCALE[1]])
                 for t, q, qd, tau in samples(synthetic.run, START)]
    [scaled] = of(proto.joint_states(published), Publish)
    np.testing.assert_array_equal(scaled.correction.alpha.alpha, model.correction.alpha.alpha)


@pytest.mark.parametrize(("kw", "message"), [
    ({"effort_scale": [1.0, 2.0, 3.0]}, "robot.effort_scale needs 1 or 2 values (one per joint), "
                                        "got 3"),
    ({"effort_scale": [0.0]}, "robot.effort_scale must be finite and non-zero, got [0.0, 0.0]"),
    ({"max_tracking_error": -0.1}, "learner.max_tracking_error must be >= 0 rad (0: no lag "
                                   "test), got -0.1"),
])
def test_bad_acceptance_parameters_are_parameter_errors(make_protocol, kw, message):
    with pytest.raises(ParamsError) as e:
        make_protocol(**kw)
    assert str(e.value) == message


# -- approach moves -------------------------------------------------------------------------
def test_an_approach_move_is_not_learned_and_its_motion_is_claimed(make_protocol, synthetic):
    proto = make_protocol()
    run_once(proto, synthetic)  # run 0 learned: a run's duration is known
    later = START + 20.0
    # the approach before run 1: the same motion, longer than a run with its rest after it
    actions = proto.reference(synthetic.reference, later, approach_tag(1), 1.0)
    assert actions == [Log("info", "approach move before iteration 1: not learned")]
    assert proto.pending is None
    d = synthetic.reference.duration
    rest = synthetic.run.q_m[-1].tolist()
    actions = proto.joint_states(samples(synthetic.run, later))
    actions += proto.joint_states([(later + d + 0.3 + 0.02 * k, rest, [0.0, 0.0], [0.0, 0.0])
                                   for k in range(100)])
    assert actions == []  # nothing learned, no "joint states without a reference"
    assert proto.tick(1.0 + d + POST_ROLL + TIMEOUT + 1.0) == []  # no run to refuse
    [publish] = of(run_once(proto, synthetic, later + 10.0, tag=1), Publish)
    assert publish.correction.iteration == 1


def test_an_approach_leaves_a_pending_run_alone(make_protocol, robot, path, synthetic):
    proto = make_protocol()
    proto.reference(synthetic.reference, START, iteration_tag(0), 0.0)
    rows = samples(synthetic.run, START)
    proto.joint_states(rows[:500])
    assert of(proto.reference(synthetic.reference, START + 20.0, approach_tag(1), 0.5), Log)
    assert proto.pending is not None and proto.pending.iteration == 0
    [publish] = of(proto.joint_states(rows[500:]), Publish)
    np.testing.assert_allclose(publish.correction.alpha.alpha,
                               offline_alpha(robot, path, synthetic), rtol=0, atol=1e-12)


def test_motion_before_the_first_approach_is_reported_when_the_first_run_arrives(
        make_protocol, synthetic):
    proto = make_protocol()
    d = synthetic.reference.duration
    move_then_rest(proto, synthetic)
    approach = START + 2 * d + 1.0
    assert not reports(proto.reference(synthetic.reference, approach, approach_tag(0), 0.0),
                       "warn")
    assert proto.joint_states(samples(synthetic.run, approach)) == []  # the approach's motion
    actions = run_once(proto, synthetic, approach + d + 1.0, tag=0)
    [warn] = reports(actions, "warn")
    assert f"stamped from {START:.1f}" in warn.message  # the motion before the approach
    assert of(actions, Publish)[0].correction.iteration == 0


# -- runs that did not run ------------------------------------------------------------------
def held(run, start: float) -> list:
    """The run's joint states with the arm held at the start (a controller that never started
    the reference)."""
    q0 = run.q_m[0].tolist()
    return [(t, q0, [0.0, 0.0], tau) for t, _, _, tau in samples(run, start)]


def test_a_run_that_never_left_the_start_is_refused_and_its_retry_learned(make_protocol,
                                                                          synthetic):
    proto = make_protocol()
    proto.reference(synthetic.reference, START, iteration_tag(0), 0.0)
    actions = proto.joint_states(held(synthetic.run, START))
    [error] = reports(actions, "error")
    excursion = np.abs(synthetic.reference.positions - synthetic.reference.positions[0]).max(0)
    assert error.message == ("iteration 0: refusing to learn: the run did not follow its "
                             "reference: the arm never left the start: joint 'joint1' moved "
                             f"0.0000 rad of the reference's {excursion[0]:.4f} rad")
    assert error.values == {ITERATION_KEY: 0}
    assert not of(actions, Publish) and proto.pending is None and proto.previous is None
    # the planner repeats run 0 after a new approach
    later = START + 10.0
    assert of(proto.reference(synthetic.reference, later, approach_tag(0), 0.0), Log)
    [publish] = of(run_once(proto, synthetic, later + 5.0, tag=0), Publish)
    assert publish.correction.iteration == 0


def lagging(run, start: float, lag: float) -> list:
    """The run's joint states with the measured motion ``lag`` s behind the reference."""
    k = round(lag / DT)
    q = np.vstack([np.repeat(run.q_m[:1], k, 0), run.q_m[:-k]])
    return [(t, q[i].tolist(), qd, tau)
            for i, (t, _, qd, tau) in enumerate(samples(run, start))]


def test_a_run_that_lags_is_refused_only_with_the_lag_test_on(make_protocol, synthetic):
    late = lagging(synthetic.run, START, 0.05)
    off = make_protocol()
    off.reference(synthetic.reference, START, iteration_tag(0), 0.0)
    assert of(off.joint_states(late), Publish)  # max_tracking_error 0: no lag test
    on = make_protocol(max_tracking_error=0.01)
    on.reference(synthetic.reference, START, iteration_tag(0), 0.0)
    actions = on.joint_states(late)
    [error] = reports(actions, "error")
    assert error.message.startswith("iteration 0: refusing to learn: the run did not follow its "
                                    "reference: the arm lagged the reference by ")
    assert error.message.endswith(" s (limit 0.01 rad)") and error.values == {ITERATION_KEY: 0}
    assert not of(actions, Publish)
    # a tracked run passes the same test
    assert of(run_once(on, synthetic, START + 10.0), Publish)


def test_a_run_held_part_way_is_refused_with_the_lag_test_on(make_protocol, synthetic):
    run = synthetic.run
    stop = np.searchsorted(run.t, 0.5 * synthetic.reference.duration)
    hold = [(t, (q if k < stop else run.q_m[stop].tolist()), qd, tau)
            for k, (t, q, qd, tau) in enumerate(samples(run, START))]
    proto = make_protocol(max_tracking_error=0.05)
    proto.reference(synthetic.reference, START, iteration_tag(3), 0.0)
    [error] = reports(proto.joint_states(hold), "error")
    assert error.message.startswith("iteration 3: refusing to learn: the run did not follow its "
                                    "reference: the arm lagged the reference by ")
    assert error.values == {ITERATION_KEY: 3}


def test_the_parameters_reach_the_protocol(robot, path):
    from ilc_learner.learner_params import protocol_from_params

    proto = protocol_from_params({"learner.max_tracking_error": 0.02,
                                  "robot.effort_scale": [2.0, 0.5]}, make_learner(robot, path))
    assert proto.max_tracking_error == 0.02
    np.testing.assert_array_equal(proto.selection.effort_scale, [2.0, 0.5])
    default = protocol_from_params({}, make_learner(robot, path))
    assert default.max_tracking_error == 0.0 and default.selection.identity
    with pytest.raises(ParamsError, match=r"robot\.effort_scale needs 1 or 2 values"):
        protocol_from_params({"robot.effort_scale": [1.0, 1.0, 1.0]}, make_learner(robot, path))

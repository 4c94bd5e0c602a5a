"""Replay drives the learner (issue 5 item 4): recorded runs replayed into a fresh learner node
reproduce the learning steps computed live (alpha and the hybrid identification).

The runs come from one real ``ilc-experiment --mode ros`` (three node processes, recorded by the
runner's RunRecorder; fixture ``recorded_experiment``). Here, on another domain (74), a fresh
:class:`LearnerNode` with the scenario's params file gets each run file's reference and
joint_states from a :class:`BagPlayer`, run 0 then run 1, as the live learner got them (so
alpha_0 is its previous correction when it learns run 1, whatever gamma2 is). The learner keys
samples by ``header.stamp`` and takes the reference's stamp as the run start, so the replay
rate does not change what it learns.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from ilc_interfaces.msg import ModelCorrection as ModelCorrectionMsg
from ilc_learner.correction import CorrectionWeights, correction_matrix_bands
from ilc_learner.correction_socp import PaperCorrectionSolver, paper_objective
from ilc_learner.learner_node import LearnerNode
from ilc_learner.learner_params import LEARNER_PARAMS
from ilc_recording.bag_io import BagReader
from ilc_recording.replay import BagPlayer
from ilc_ros_common.correction_msg import msg_to_model_correction
from ilc_ros_common.diagnostics import diagnostic_values
from ilc_ros_common.topics import (
    CORRECTION_QOS,
    CORRECTION_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    TRAJECTORY_TOPIC,
)
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from robot_path.params import get, load_params_file

DOMAIN_ID = 74
PAPER_DOMAIN_ID = 75
TRAJ = "/" + TRAJECTORY_TOPIC
JS = "/" + JOINT_STATES_TOPIC
CORR = "/" + CORRECTION_TOPIC
RATE = 10.0


class Probe(Node):
    """Keeps the corrections and the non-OK diagnostics published on the replay domain."""

    def __init__(self, context: Context) -> None:
        super().__init__("replay_probe", context=context)
        self.lock = threading.Lock()
        self.corrections: list[ModelCorrectionMsg] = []
        self.problems: list[str] = []
        self.create_subscription(ModelCorrectionMsg, CORRECTION_TOPIC, self._on_corr,
                                 CORRECTION_QOS)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diag,
                                 DIAGNOSTICS_QOS)

    def _on_corr(self, msg: ModelCorrectionMsg) -> None:
        with self.lock:
            self.corrections.append(msg)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        with self.lock:
            self.problems += [f"{st.name}: {st.message} {diagnostic_values(st)}"
                              for st in msg.status if st.level != b"\x00"]

    def count(self) -> int:
        with self.lock:
            return len(self.corrections)


def recorded_correction(path: Path):
    """The one model correction message of a completed run file (as the recording decodes it)."""
    with BagReader(path) as bag:
        meta = bag.metadata_record()
        assert (meta["end_reason"], meta["complete"]) == ("correction", "true"), meta
        (corr,) = [m.message for m in bag.messages([CORR])]
    return corr


def test_replayed_runs_reproduce_the_live_corrections(make_ros, recorded_experiment):
    exp = recorded_experiment
    files = [exp.bag_dir / f"run_{i:03d}.mcap" for i in range(2)]
    live = [recorded_correction(f) for f in files]
    ros = make_ros(params_file=exp.scenario_file)  # the nodes' params, as in the experiment
    learner = ros.add(LearnerNode(context=ros.context))
    probe = ros.add(Probe(ros.context))
    t0 = time.monotonic()
    for i, path in enumerate(files):
        player = ros.add(BagPlayer(path, rate=RATE, topics=[TRAJ, JS], context=ros.context,
                                   node_name=f"player_{i}"))
        assert player.wait_for_subscribers(10.0)
        time.sleep(0.3)  # the learner's readers match the player's writers too
        player.play()
        assert player.wait(30.0) and player.error is None
        assert ros.wait_for(lambda i=i: probe.count() == i + 1, 15.0), probe.problems
        ros.remove(player)
    replay_s = time.monotonic() - t0
    assert probe.problems == []
    assert learner.previous is not None and learner.previous.iteration == 1

    for i, (rec, new) in enumerate(zip(live, probe.corrections)):
        step_live, step_new = msg_to_model_correction(rec), msg_to_model_correction(new)
        a, b = step_live.alpha, step_new.alpha
        assert (a.iteration, b.iteration) == (i, i)
        assert a.joint_names == b.joint_names == learner.robot.joint_names
        assert a.alpha.shape == b.alpha.shape and np.abs(a.alpha).max() > 0.1  # learned
        np.testing.assert_allclose(b.s, a.s, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(b.alpha, a.alpha, rtol=0.0, atol=1e-9)
        # hybrid (the scenario's mode): the identification of the same run travels with it
        assert step_live.identified is not None and step_new.identified is not None
        np.testing.assert_allclose(step_new.identified.vector(), step_live.identified.vector(),
                                   rtol=0.0, atol=1e-9)
    # the two corrections differ: run 1 learned something of its own
    alphas = [msg_to_model_correction(rec).alpha.alpha for rec in live]
    assert np.abs(alphas[1] - alphas[0]).max() > 1e-3
    print(f"replayed {len(files)} runs at rate {RATE:g} in {replay_s:.1f} s")


def test_replay_into_a_paper_objective_learner(make_ros, recorded_experiment):
    """The same recorded runs replayed into a learner with ``learner.objective: paper``: each
    correction is eq. 7 solved on the run's dtau. The live (squared) correction gives that dtau
    exactly: [(1 + g1 + g2) I + g3 D'D] alpha_sq = dtau + g2 alpha_sq_prev."""
    exp = recorded_experiment
    params = load_params_file(exp.scenario_file)
    spec = {s.name: s for s in LEARNER_PARAMS}
    w = CorrectionWeights(*(float(get(params, spec[f"learner.gamma{k}"])) for k in (1, 2, 3)))
    files = [exp.bag_dir / f"run_{i:03d}.mcap" for i in range(2)]
    live = [msg_to_model_correction(recorded_correction(f)).alpha.alpha for f in files]
    ros = make_ros(domain_id=PAPER_DOMAIN_ID, params_file=exp.scenario_file)
    paper = [Parameter("learner.objective", Parameter.Type.STRING, "paper")]
    learner = ros.add(LearnerNode(context=ros.context, parameter_overrides=paper))
    assert learner.learner.objective == "paper"
    probe = ros.add(Probe(ros.context))
    for i, path in enumerate(files):
        player = ros.add(BagPlayer(path, rate=RATE, topics=[TRAJ, JS], context=ros.context,
                                   node_name=f"paper_player_{i}"))
        assert player.wait_for_subscribers(10.0)
        time.sleep(0.3)
        player.play()
        assert player.wait(30.0) and player.error is None
        assert ros.wait_for(lambda i=i: probe.count() == i + 1, 15.0), (probe.count(),
                                                                         probe.problems)
        ros.remove(player)
    assert probe.problems == []
    bands = correction_matrix_bands(live[0].shape[0], w)
    matrix = np.diag(bands[1]) + np.diag(bands[0, 1:], 1) + np.diag(bands[2, :-1], -1)
    solver = PaperCorrectionSolver(w)
    prev_sq, prev_paper = None, None
    for i, (sq, new) in enumerate(zip(live, probe.corrections)):
        dtau = matrix @ sq - (0.0 if prev_sq is None else w.g2 * prev_sq)
        expected = solver.solve(dtau, prev_paper)
        got = msg_to_model_correction(new).alpha
        assert got.iteration == i
        scale = np.abs(dtau).max()
        # Sums of plain norms are not strictly convex: the optimal value is unique, the
        # minimizer need not be (the hybrid residual has flat stretches). Per joint, the
        # replayed alpha is optimal for eq. 7 on this dtau and close to the reference solve.
        best = paper_objective(expected, dtau, prev_paper, w)
        assert np.all(paper_objective(got.alpha, dtau, prev_paper, w) <= best * (1 + 1e-7) + 1e-12)
        np.testing.assert_allclose(got.alpha, expected, rtol=0.0, atol=1e-4 * scale)
        assert np.abs(got.alpha - sq).max() > 1e-3 * scale  # a different problem was solved
        prev_sq, prev_paper = sq, got.alpha

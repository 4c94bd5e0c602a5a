"""RunRouter: the recorder's run rules without DDS or files (pure, deterministic times)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from ilc_recording import run_router
from ilc_recording.run_router import (
    EndReason,
    Finish,
    MessageKind,
    Open,
    RunRouter,
    Write,
)
from ilc_ros_common.protocol_actions import Log

REF, CORR, DIAG = MessageKind.REFERENCE, MessageKind.CORRECTION, MessageKind.DIAGNOSTICS
JS, CLOCK, OTHER = MessageKind.JOINT_STATE, MessageKind.CLOCK, MessageKind.OTHER
S = 1_000_000_000  # ns per s
GRACE = 2.0


class Files:
    """Carries out the router's actions the way the recorder does, into lists."""

    def __init__(self, **kwargs) -> None:
        self.router: RunRouter[str] = RunRouter(grace_s=GRACE, **kwargs)
        self.open: dict[int, tuple[str, list[str]]] = {}
        self.finished: dict[str, tuple[EndReason, bool, list[str]]] = {}
        self.notes: list[Log] = []
        self.now = 0.0

    def apply(self, actions) -> None:
        for a in actions:
            if isinstance(a, Open):
                assert a.iteration not in self.open, f"iteration {a.iteration} opened twice"
                self.open[a.iteration] = (a.stem, [])
            elif isinstance(a, Write):
                self.open[a.iteration][1].append(a.payload)
            elif isinstance(a, Finish):
                stem, payloads = self.open.pop(a.iteration)
                self.finished[stem] = (a.reason, a.complete, payloads)
            else:
                self.notes.append(a)

    def send(self, kind: MessageKind, key: int | None, payload: str, dt: float = 0.01) -> None:
        self.now += dt
        self.apply(self.router.route(kind, key, payload, self.now))

    def wait(self, seconds: float) -> None:
        self.now += seconds
        self.apply(self.router.expire(self.now))

    def stop(self) -> None:
        self.apply(self.router.stop())


def test_one_run_after_another_each_in_its_own_file():
    f = Files()
    f.send(REF, 10 * S, "ref0")
    for t in (10, 11, 12):
        f.send(JS, t * S, f"js0@{t}")
    f.send(CLOCK, 12 * S, "clock0")
    f.send(DIAG, 0, "diag0")
    f.send(CORR, 0, "corr0")
    f.send(JS, 13 * S, "js0@13")  # the post-roll after the correction still belongs to run 0
    assert f.router.open_iterations == [0] and not f.finished
    f.send(DIAG, 1, "plan1")  # the planner's report before its reference: kept for run 1
    f.send(REF, 14 * S, "ref1")
    assert f.router.open_iterations == [0, 1]
    f.send(JS, 14 * S, "js1@14")  # a joint state of run 1: run 0's samples are all in
    assert f.finished["run_000"] == (EndReason.CORRECTION, True,
                                     ["ref0", "js0@10", "js0@11", "js0@12", "clock0", "diag0",
                                      "corr0", "js0@13"])
    assert f.open[1] == ("run_001", ["plan1", "ref1", "js1@14"])
    assert f.router.current_iteration == 1


def test_overtaken_run_stays_open_until_its_correction():
    f = Files()
    f.send(REF, 10 * S, "ref0")
    f.send(JS, 10 * S, "js0")
    f.send(REF, 13 * S, "ref1")  # reference 1 overtakes correction 0
    assert any("next reference before its model correction" in n.text for n in f.notes)
    f.send(JS, 12 * S, "js0-late")  # stamped before run 1's start: run 0's
    f.send(JS, 13 * S - S // 200, "js1-early")  # within the stamp tolerance of run 1's start
    f.send(JS, 13 * S, "js1")
    f.send(OTHER, None, "other")  # newest run waiting for its correction
    assert f.router.open_iterations == [0, 1]
    f.send(CORR, 0, "corr0")  # run 1 already has joint states: run 0 is finished at once
    assert f.finished["run_000"] == (EndReason.CORRECTION, True,
                                     ["ref0", "js0", "js0-late", "corr0"])
    assert f.open[1][1] == ["ref1", "js1-early", "js1", "other"]


def test_overtaken_run_without_correction_ends_superseded_after_the_grace():
    f = Files()
    f.send(REF, 10 * S, "ref0")
    f.send(REF, 13 * S, "ref1")
    f.wait(GRACE - 0.1)
    assert f.router.open_iterations == [0, 1]
    f.wait(0.2)
    assert f.router.open_iterations == [1]
    assert f.finished["run_000"] == (EndReason.SUPERSEDED, False, ["ref0"])
    assert any("no model correction within 2 s" in n.text for n in f.notes)


def test_a_later_correction_supersedes_the_runs_before_it():
    f = Files()
    f.send(REF, 10 * S, "ref0")
    f.send(REF, 13 * S, "ref1")
    f.send(CORR, 1, "corr1")
    assert f.finished["run_000"][:2] == (EndReason.SUPERSEDED, False)
    assert f.open[1][1] == ["ref1", "corr1"]


def test_grace_counts_from_the_runs_last_own_message():
    f = Files()
    f.send(REF, 10 * S, "ref0")
    f.send(CORR, 0, "corr0")
    for k in range(5):  # a lagging tail: one joint state every 0.8 grace
        f.wait(0.8 * GRACE)
        f.send(JS, (11 + k) * S, f"tail{k}")
    assert f.router.open_iterations == [0]
    f.wait(GRACE + 0.01)
    reason, complete, payloads = f.finished["run_000"]
    assert (reason, complete) == (EndReason.CORRECTION, True)
    assert payloads[-5:] == [f"tail{k}" for k in range(5)]


def test_iterations_follow_the_corrections_and_never_repeat():
    f = Files(first_iteration=3)
    f.send(CORR, 6, "corr6")  # a transient-local correction from before the recorder started
    f.send(REF, 10 * S, "ref7")
    assert f.open[7] == ("run_007", ["corr6", "ref7"])
    f.send(REF, 12 * S, "ref8")  # no correction 7 yet: the next iteration all the same
    assert f.router.open_iterations == [7, 8]


def test_diagnostics_go_to_the_run_they_name():
    f = Files()
    f.send(REF, 10 * S, "ref0")
    f.send(CORR, 0, "corr0")
    f.send(REF, 13 * S, "ref1")
    f.send(DIAG, 0, "diag0-late")  # the learner's report of run 0 after run 1 started
    f.send(DIAG, 1, "diag1")
    f.send(DIAG, 2, "plan2")  # names a run not started yet: kept for it
    f.send(DIAG, None, "no-iteration")  # newest run still waiting for its correction
    assert f.open[0][1] == ["ref0", "corr0", "diag0-late"]
    assert f.open[1][1] == ["ref1", "diag1", "no-iteration"]
    assert f.router.kept == 1
    f.send(CORR, 1, "corr1")
    f.send(REF, 16 * S, "ref2")
    assert f.open[2][1] == ["plan2", "ref2"]


def test_stop_finishes_every_run_and_keeps_the_rest_in_a_pending_file():
    f = Files()
    f.send(JS, 1 * S, "idle")  # before any run: kept
    f.send(REF, 10 * S, "ref0")
    f.send(CORR, 0, "corr0")
    f.send(REF, 13 * S, "ref1")
    f.send(CORR, 5, "corr5")  # names no open run: into the run waiting for its correction
    assert any("correction for iteration 5 during run 1" in n.text for n in f.notes)
    f.send(DIAG, 9, "diag9")  # a run not started yet: kept
    f.stop()
    assert f.finished["run_000"] == (EndReason.CORRECTION, True, ["idle", "ref0", "corr0"])
    assert f.finished["run_001"] == (EndReason.STOPPED, False, ["ref1", "corr5"])
    assert f.finished["pending_006"] == (EndReason.STOPPED, False, ["diag9"])
    assert not f.open and f.router.kept == 0
    f.stop()  # idempotent
    assert len(f.finished) == 3


def test_stop_during_a_run_ends_it_stopped():
    f = Files()
    f.send(REF, 0, "ref0")  # stamp 0: start unknown, every joint state is its own
    f.send(JS, 5 * S, "js")
    f.stop()
    assert f.finished["run_000"] == (EndReason.STOPPED, False, ["ref0", "js"])


@pytest.mark.parametrize("kwargs", [{"grace_s": -1.0}, {"stamp_tolerance_s": -0.1},
                                    {"grace_s": float("nan")}])
def test_negative_grace_or_tolerance_is_refused(kwargs):
    with pytest.raises(ValueError, match="must be >= 0"):
        RunRouter(**kwargs)


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    return out | {n.module for n in ast.walk(tree)
                  if isinstance(n, ast.ImportFrom) and n.module and n.level == 0}


def test_router_needs_no_ros_and_the_package_no_algorithm_package():
    package = Path(run_router.__file__).parent
    imported = _imported_modules(package / "run_router.py") - {"ilc_ros_common.protocol_actions"}
    assert {m.split(".")[0] for m in imported} <= {"__future__", "dataclasses", "enum", "typing"}
    algorithms = {"robot_path", "topt_planner", "ilc_learner", "robot_sim", "ilc_experiment"}
    # the time conversions, and the robot's model and link tree for the recorded 3D view
    shared = {"robot_path.stamps", "robot_path.robot_model", "robot_path.params",
              "robot_path.reference", "robot_path.link_frames", "robot_path.robot_description",
              "robot_path.joint_selection", "robot_path.jtc_interpolation",
              "robot_path.description"}
    for module in package.glob("*.py"):
        used = {m for m in _imported_modules(module) if m.split(".")[0] in algorithms}
        assert used <= shared, f"{module.name} imports {sorted(used)}"


def test_a_lagging_recorder_keeps_waiting_for_a_correction_behind_the_next_reference():
    # The recorder drains a joint-state backlog: wall time passes, the stamps it routes do not.
    f = Files()
    f.send(REF, 10 * S, "ref0")
    f.send(JS, 10 * S, "js0")
    f.send(REF, 13 * S, "ref1")  # reference 1 taken before correction 0 (queued behind it)
    f.send(JS, 13 * S, "js1@13")
    f.wait(3 * GRACE)  # wall time alone does not give up on run 0 ...
    f.send(JS, 13 * S + S, "js1@14")  # ... nor 1 s of stamps (< the 2 s grace)
    f.wait(GRACE)
    assert f.router.open_iterations == [0, 1]
    f.send(CORR, 0, "corr0")
    assert f.finished["run_000"] == (EndReason.CORRECTION, True, ["ref0", "js0", "corr0"])
    # Once both the wall time and the stamps passed the grace, an overtaken run gives up.
    f.send(REF, 16 * S, "ref2")
    f.send(JS, 16 * S + GRACE * S + 1, "js2")
    f.wait(GRACE + 0.01)
    assert f.finished["run_001"][:2] == (EndReason.SUPERSEDED, False)


def test_a_retry_takes_the_correction_and_a_repeated_correction_completes_nothing_more():
    # run 3, then the planner's retry of it (same tag): the correction belongs to the newest try
    router: RunRouter[str] = RunRouter(grace_s=GRACE, first_iteration=3)
    finished: dict[int, tuple[int, EndReason, bool]] = {}  # file -> (iteration, reason, complete)

    def run(actions):
        for a in actions:
            if isinstance(a, Finish):
                finished[a.file] = (a.iteration, a.reason, a.complete)

    run(router.route(REF, 10 * S, "ref3", 0.0, tag=3))
    run(router.route(JS, 10 * S, "js3", 0.1))
    run(router.route(REF, 20 * S, "ref3-retry", 1.0, tag=3))
    run(router.route(JS, 20 * S, "js3-retry", 1.1))
    run(router.route(CORR, 3, "corr3", 1.5))
    assert finished == {1: (3, EndReason.SUPERSEDED, False)}  # the first try, at once
    run(router.route(REF, 25 * S, "ref4", 1.6, tag=4))
    run(router.route(JS, 25 * S, "js4", 1.7))
    assert finished[2] == (3, EndReason.CORRECTION, True)
    # a restarted learner publishes its held correction 3 again: it completes no other run
    run(router.route(CORR, 3, "corr3-again", 1.8))
    run(router.stop())
    assert [f for f, (k, _, complete) in finished.items() if k == 3 and complete] == [2]



class Tries:
    """Carries out actions by file number (several tries of one iteration can be open)."""

    def __init__(self, first_iteration: int) -> None:
        self.router: RunRouter[str] = RunRouter(grace_s=GRACE, first_iteration=first_iteration)
        self.finished: dict[int, tuple[int, EndReason, bool]] = {}  # file -> (k, reason, complete)
        self.written: dict[int, list[str]] = {}
        self.notes: list[str] = []

    def apply(self, actions) -> None:
        for a in actions:
            if isinstance(a, Finish):
                self.finished[a.file] = (a.iteration, a.reason, a.complete)
            elif isinstance(a, Write):
                self.written.setdefault(a.file, []).append(a.payload)
            elif isinstance(a, Log):
                self.notes.append(a.text)

    def send(self, kind: MessageKind, key: int | None, payload: str, now: float,
             tag: int | None = None) -> None:
        self.apply(self.router.route(kind, key, payload, now, tag=tag))

    def complete(self, iteration: int) -> list[int]:
        """Files finished complete for ``iteration``."""
        return [f for f, (k, _, done) in self.finished.items() if k == iteration and done]


def test_a_correction_already_recorded_completes_no_later_try_of_its_iteration():
    # Run 3 learned (its correction in), then a try of 3 the planner sent before that correction
    # reached it (a retry, or a restarted planner's resume, crossing the correction in flight),
    # the learner's reports for run 3 late behind it, then correction 3 again (a restarted
    # learner holding it): the first correction is the one the planner planned run 4 from, and
    # the learned run's file keeps its reports.
    t = Tries(first_iteration=3)
    t.send(REF, 10 * S, "ref3", 0.0, tag=3)
    t.send(JS, 10 * S, "js3", 0.1)
    t.send(CORR, 3, "corr3", 0.5)
    t.send(REF, 20 * S, "ref3-again", 1.0, tag=3)
    t.send(JS, 20 * S, "js3-again", 1.1)
    t.send(DIAG, 3, "report3a", 1.2)
    t.send(DIAG, 3, "report3", 1.3)
    assert t.router.run_recorded(3, 20 * S)  # the learned try, though a newer one is open
    assert not t.finished, t.finished  # a later try of 3 does not end the learned one's file
    t.apply(t.router.expire(1.3 + GRACE + 0.1))
    assert t.finished == {1: (3, EndReason.CORRECTION, True)}, t.finished
    assert t.written[1] == ["ref3", "js3", "corr3", "report3a", "report3"], t.written
    assert t.router.run_recorded(3, 20 * S)
    t.send(CORR, 3, "corr3-again", 3.5)
    t.send(REF, 30 * S, "ref4", 4.0, tag=4)
    t.send(JS, 30 * S, "js4", 4.1)
    t.apply(t.router.stop())
    assert t.complete(3) == [1], t.finished
    assert t.finished[2][2] is False and "corr3-again" in t.written[2], (t.finished, t.written)
    assert any("iteration 3 again: run 3 is recorded complete" in n for n in t.notes), t.notes


def test_a_repeated_correction_joins_its_own_open_run_not_a_newer_try():
    t = Tries(first_iteration=3)
    t.send(REF, 10 * S, "ref3", 0.0, tag=3)
    t.send(JS, 10 * S, "js3", 0.1)
    t.send(CORR, 3, "corr3", 0.2)
    t.send(REF, 20 * S, "ref3-again", 0.3, tag=3)  # no sample of it yet: run 3 stays open
    t.send(CORR, 3, "corr3-again", 0.4)
    assert t.written[1] == ["ref3", "js3", "corr3", "corr3-again"], t.written
    t.apply(t.router.stop())
    assert t.complete(3) == [1], t.finished
    assert t.finished[2] == (3, EndReason.STOPPED, False), t.finished

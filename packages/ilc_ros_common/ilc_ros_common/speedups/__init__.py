"""The speed machinery of the ROS loop, switched on in one call per process.

Nothing outside this package needs it to be correct: without it the nodes build rclpy messages,
publish in line and run with the C library's and BLAS's defaults, and give the same results.

* :func:`enable_process` (``ilc_ros_common.node_main.run_node``, every node process):

  - the fast wire paths of :mod:`ilc_ros_common.wire`: references (:mod:`.trajectory_cdr`) and
    joint states and ``/clock`` (:mod:`.joint_state_cdr`) as CDR bytes written and read with
    numpy, headers read from the bytes (:mod:`.cdr_header`), the simulator's joint states and
    ``/clock`` written on a thread of their own (:mod:`.publish_thread`);
  - glibc malloc keeps the memory an iteration frees for the next one (:mod:`.malloc_tuning`);
  - one BLAS thread (:mod:`.blas_threads`);
  - the optional profile report when the environment asks for it (:mod:`.profile`).

* :func:`enable_runner` (``ilc_experiment.ros_experiment.run_ros``): the node processes' BLAS
  pools of one thread from their start and no GL in them; CPU placement of the processes and
  threads, a lower priority for the runner's helper threads (:mod:`.cpu_placement`); the Fast
  DDS shared-memory segments of killed nodes removed at the end (:mod:`.shm_segments`); the
  nodes' profile report on request. See :class:`~.runner.RunnerSpeedups`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, MutableMapping
from contextlib import AbstractContextManager, contextmanager

_active = False


def active() -> bool:
    """True once :func:`enable_process` ran in this process (the fast wire paths are on)."""
    return _active


def enable_process() -> AbstractContextManager[None]:
    """Switch this process's speed machinery on. Returns a context manager that switches the
    fast wire paths off again and restores the BLAS pools on exit (malloc keeps its settings);
    a caller that keeps them for the process's life just drops it."""
    global _active
    from ilc_ros_common.speedups.blas_threads import limit_blas_threads
    from ilc_ros_common.speedups.malloc_tuning import keep_freed_memory
    from ilc_ros_common.speedups.profile import PROFILE, profile_from_env

    keep_freed_memory()  # no page faults for memory used every iteration
    blas = limit_blas_threads()
    PROFILE.enabled = profile_from_env()
    _active = True

    @contextmanager
    def on() -> Iterator[None]:
        global _active
        try:
            yield
        finally:
            _active = False
            blas.__exit__(None, None, None)

    return on()


def enable_runner(env: MutableMapping[str, str], *, pin_cpus: bool = True,
                  learner_nice: int | None = None, helper_nice: int = 10,
                  profile: bool = False, echo: Callable[[str], object] = print):
    """The runner's speed machinery (:class:`~.runner.RunnerSpeedups`, a context manager around
    the experiment); ``env`` is the node processes' environment, changed here."""
    from ilc_ros_common.speedups.runner import RunnerSpeedups

    return RunnerSpeedups(env, pin_cpus=pin_cpus, learner_nice=learner_nice,
                          helper_nice=helper_nice, profile=profile, echo=echo)

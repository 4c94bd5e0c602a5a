"""How the nodes put references, joint states and ``/clock`` on the wire and take them off it.

The seam between the nodes and the speed machinery: a node calls these plainly; with
:func:`ilc_ros_common.speedups.enable_process` on (``run_node``) they take the fast paths (CDR
bytes written and read with numpy, the simulator's writes on a thread of their own), otherwise
they build and read rclpy messages (:mod:`ilc_ros_common.conversions`). Both give the same bytes
on the wire and the same values to the node. Topics and QoS: :mod:`ilc_ros_common.topics`.

* :func:`reference_publisher`, :func:`publish_reference`: the planner's reference;
* :func:`subscribe_references`: a reference as :class:`IncomingReference` (its frame at once,
  the arrays on :meth:`~IncomingReference.decode`), from transient-local and volatile publishers
  alike (:mod:`ilc_ros_common.open_subscription`);
* :func:`subscribe_joint_states`: joint states as ``(stamp s, position, velocity, effort)``,
  in batches per executor wake-up (:mod:`ilc_ros_common.subscriptions`);
* :class:`StateStream`: the simulator's joint states and ``/clock``, in order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from robot_path.reference import JointReference
from robot_path.stamps import ns_int, sec_nanosec_int
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ilc_ros_common import speedups
from ilc_ros_common.conversions import (
    joint_state_msg,
    msg_to_reference,
    reference_to_msg,
    time_to_seconds,
)
from ilc_ros_common.open_subscription import create_open_subscription
from ilc_ros_common.speedups.cdr_header import cdr_frame_id
from ilc_ros_common.speedups.joint_state_cdr import JointStateCdr, clock_cdr
from ilc_ros_common.speedups.profile import PROFILE, WALL_PUBLISH_THREAD_KEY
from ilc_ros_common.speedups.publish_thread import PublishThread
from ilc_ros_common.speedups.trajectory_cdr import cdr_to_reference, reference_to_cdr
from ilc_ros_common.subscriptions import subscribe_draining
from ilc_ros_common.topics import (
    CLOCK_TOPIC,
    JOINT_STATES_TOPIC,
    TRAJECTORY_QOS,
    TRAJECTORY_TOPIC,
)

#: ``/clock`` publisher depth.
CLOCK_DEPTH = 10
#: Joint states and /clock messages queued for the simulator's publish thread at most (ten
#: ticks of 200 samples): the stepping does not run far ahead of the writes in a long run.
PUBLISH_BACKLOG = 2000


# -- references --------------------------------------------------------------------------------
def reference_publisher(node: Node) -> Publisher:
    """The reference publisher (``TRAJECTORY_TOPIC``, ``TRAJECTORY_QOS``)."""
    return node.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, TRAJECTORY_QOS)


def publish_reference(pub: Publisher, ref: JointReference, stamp_s: float,
                      frame_id: str = "") -> None:
    """Publish ``ref`` with ``header.stamp`` = ``stamp_s`` (s, its start; 0: on receipt) and
    ``header.frame_id`` = ``frame_id``."""
    if speedups.active():
        pub.publish(reference_to_cdr(ref, stamp_s, frame_id=frame_id))
        return
    msg = reference_to_msg(ref, frame_id)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec_nanosec_int(ns_int(stamp_s))
    pub.publish(msg)


class IncomingReference:
    """A received reference: :attr:`frame_id` at once (run identity), the arrays on
    :meth:`decode`."""

    def __init__(self, frame_id: str, decode: Callable[[], tuple[JointReference, float]]
                 ) -> None:
        self.frame_id = frame_id
        self._decode = decode

    def decode(self) -> tuple[JointReference, float]:
        """``(reference, header.stamp s)``; raises ``robot_path.reference.ReferenceError`` on
        inconsistent points."""
        return self._decode()


def subscribe_references(node: Node, callback: Callable[[IncomingReference], None]) -> list:
    """Subscribe the reference topic (transient-local and volatile publishers alike, each
    message once); ``callback`` gets each as an :class:`IncomingReference`. Returns the
    subscriptions."""
    if speedups.active():
        def on_bytes(data: bytes) -> None:
            callback(IncomingReference(cdr_frame_id(data), lambda: cdr_to_reference(data)))

        return create_open_subscription(node, JointTrajectory, TRAJECTORY_TOPIC, on_bytes,
                                        TRAJECTORY_QOS, raw=True)

    def on_msg(msg: JointTrajectory) -> None:
        callback(IncomingReference(msg.header.frame_id,
                                   lambda: (msg_to_reference(msg),
                                            time_to_seconds(msg.header.stamp))))

    return create_open_subscription(node, JointTrajectory, TRAJECTORY_TOPIC, on_msg,
                                    TRAJECTORY_QOS)


# -- joint states ------------------------------------------------------------------------------
def subscribe_joint_states(node: Node, joint_names: Sequence[str],
                           on_sample: Callable[[float, Any, Any, Any], None], qos: QoSProfile,
                           on_other: Callable[[list[str]], None] | None = None, *,
                           on_named: Callable[[list[str], float, Any, Any, Any], None] | None
                           = None) -> Subscription:
    """Subscribe ``joint_states`` with ``qos``: ``on_sample(stamp s, position rad, velocity
    rad/s, effort N m)`` for each message of the joints ``joint_names`` in this order (arrays
    as rclpy's messages hold them, ``array('d')``), ``on_other(names)`` for a message of other
    joints or in another order; with ``on_named``, ``on_named(names, stamp, position,
    velocity, effort)`` gets such a message with its values instead (a driver's, for
    :class:`robot_path.joint_selection.JointSelection`)."""
    names = tuple(joint_names)

    def on_msg(msg: JointState) -> None:
        if tuple(msg.name) != names:
            if on_named is not None:
                on_named(list(msg.name), time_to_seconds(msg.header.stamp), msg.position,
                         msg.velocity, msg.effort)
            elif on_other is not None:
                on_other(list(msg.name))
            return
        on_sample(time_to_seconds(msg.header.stamp), msg.position, msg.velocity, msg.effort)

    if not speedups.active():
        return subscribe_draining(node, JointState, JOINT_STATES_TOPIC, on_msg, qos)
    cdr = JointStateCdr(names)

    def on_bytes(data: bytes) -> None:
        sample = cdr.decode(data)
        if sample is None:  # another layout (names, frame, sizes): rclpy reads it
            on_msg(deserialize_message(data, JointState))
        else:
            on_sample(*sample)

    return subscribe_draining(node, JointState, JOINT_STATES_TOPIC, on_bytes, qos, raw=True)


class StateStream:
    """The simulator's ``joint_states`` (``qos``) and ``/clock``, published by ``node`` in the
    order given. With the speed machinery on, the batches go out from a thread of their own
    (:mod:`ilc_ros_common.speedups.publish_thread`) while the simulator steps on."""

    def __init__(self, node: Node, joint_names: Sequence[str], qos: QoSProfile) -> None:
        self.names = tuple(joint_names)
        self._js = node.create_publisher(JointState, JOINT_STATES_TOPIC, qos)
        self._clock = node.create_publisher(Clock, CLOCK_TOPIC, CLOCK_DEPTH)
        self._fast = speedups.active()
        self._cdr = JointStateCdr(self.names) if self._fast else None
        self._thread = (PublishThread(f"{node.get_name()}-publish", max_pending=PUBLISH_BACKLOG)
                        if self._fast else None)
        self._thread_busy = 0.0

    @property
    def subscription_count(self) -> int:
        """Matched ``joint_states`` subscriptions."""
        return self._js.get_subscription_count()

    def samples(self, stamps_ns: np.ndarray, q: np.ndarray, qd: np.ndarray, effort: np.ndarray,
                clocks: Sequence[tuple[int, float]] = ()) -> None:
        """Joint states of K samples (stamps ``(K,)`` whole ns ``int64``; position rad,
        velocity rad/s, effort N m ``(K, n)``) and ``/clock`` messages: ``(i, t s)`` goes out
        just before joint state i (i = K: after the last)."""
        k = len(stamps_ns)
        order = sorted(clocks, key=lambda c: c[0])
        if self._fast:
            rows = self._cdr.encode(stamps_ns, q, qd, effort)
            items, a = [], 0
            js, clock = self._js.publish, self._clock.publish
            for i, t in order:
                i = min(int(i), k)
                items += [(js, row.tobytes()) for row in rows[a:i]]
                items.append((clock, clock_cdr(t)))
                a = i
            items += [(js, row.tobytes()) for row in rows[a:]]
            self._thread.submit(items)
        else:
            c = 0
            for i in range(k + 1):
                while c < len(order) and order[c][0] <= i:
                    self._clock.publish(_clock_msg(order[c][1]))
                    c += 1
                if i < k:
                    msg = joint_state_msg(self.names, 0.0, np.asarray(q[i]), np.asarray(qd[i]),
                                          np.asarray(effort[i]))
                    msg.header.stamp.sec, msg.header.stamp.nanosec = \
                        sec_nanosec_int(int(stamps_ns[i]))
                    self._js.publish(msg)

    def drain(self) -> Exception | None:
        """Wait until everything given is published; the first publish error since the last
        drain (None: none). The profile gets the publish thread's writes since then."""
        if self._thread is None:
            return None
        self._thread.drain()
        busy = self._thread.busy_s
        PROFILE.add(WALL_PUBLISH_THREAD_KEY, busy - self._thread_busy)
        self._thread_busy = busy
        error, self._thread.error = self._thread.error, None
        return error

    def close(self) -> None:
        """Publish what is queued and stop the publish thread."""
        if self._thread is not None:
            self._thread.close()


def _clock_msg(t_s: float) -> Clock:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = sec_nanosec_int(ns_int(t_s))
    return msg

"""The suite's topics: name, message type and QoS, defined once.

Everything the recorder must keep is RELIABLE with KEEP_ALL history (nothing it records may
be dropped by a full history). Lockstep topics are VOLATILE: the orchestrator makes sure
every reader is matched before the first step. Status and events are TRANSIENT_LOCAL so a
start signal or an error is not missed by a reader that matched late.

What the loop exchanges and what the recording holds differ on purpose. The critical path
is one message each way per step (``/pos/measurement``, ``/pos/command``); the recording
holds the plant's and the controller's samples in blocks of steps (``/pos/plant/samples``,
``/pos/controller/samples``): every sample of every step, in a few messages per second,
so the recorder's per-message cost stays off the loop. The per-step truth and diagnostics
topics are what a replay expands the blocks into.
"""

from dataclasses import dataclass
from typing import Dict

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from pos_common.topic_names import (CLOCK, COMMAND, CONTROLLER_SAMPLES, DIAGNOSTICS, EVENTS,
                                    MEASUREMENT, PLANT_SAMPLES, RECORDER_STATUS, REFERENCE,
                                    RECORDED_TOPICS, STATUS, TRUTH, relative_name)

__all__ = [
    'TopicSpec', 'TOPICS', 'RECORDED_TOPICS', 'RECORDABLE_TOPICS', 'EXPANDED_TOPICS',
    'MEASUREMENT', 'COMMAND', 'TRUTH', 'REFERENCE', 'DIAGNOSTICS', 'PLANT_SAMPLES',
    'CONTROLLER_SAMPLES', 'STATUS', 'EVENTS', 'CLOCK', 'RECORDER_STATUS', 'subscribe',
    'relative_name',
]


_LOCKSTEP = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
_LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
_MONITOR = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


@dataclass(frozen=True)
class TopicSpec:
    """A topic of the suite.

    Attributes
    ----------
    name : str
        Absolute topic name.
    type_name : str
        ROS type, ``pkg/msg/Type``.
    qos : QoSProfile
        Profile used by both its writers and its readers.
    """

    name: str
    type_name: str
    qos: QoSProfile


TOPICS: Dict[str, TopicSpec] = {spec.name: spec for spec in (
    TopicSpec(MEASUREMENT, 'pos_pointing_msgs/msg/TiltMeasurement', _LOCKSTEP),
    TopicSpec(COMMAND, 'pos_pointing_msgs/msg/DriveCommand', _LOCKSTEP),
    TopicSpec(TRUTH, 'pos_pointing_msgs/msg/PlantTruth', _LOCKSTEP),
    TopicSpec(REFERENCE, 'pos_pointing_msgs/msg/ReferenceChunk', _LOCKSTEP),
    TopicSpec(DIAGNOSTICS, 'pos_pointing_msgs/msg/ControllerDiagnostics', _LOCKSTEP),
    TopicSpec(PLANT_SAMPLES, 'pos_pointing_msgs/msg/PlantSamples', _LOCKSTEP),
    TopicSpec(CONTROLLER_SAMPLES, 'pos_pointing_msgs/msg/ControllerSamples', _LOCKSTEP),
    TopicSpec(CLOCK, 'rosgraph_msgs/msg/Clock', _LOCKSTEP),
    TopicSpec(STATUS, 'pos_pointing_msgs/msg/ExperimentStatus', _LATCHED),
    TopicSpec(EVENTS, 'pos_pointing_msgs/msg/Event', _LATCHED),
    # The recorder's own progress: for monitoring, not itself recorded.
    TopicSpec(RECORDER_STATUS, 'pos_pointing_msgs/msg/ExperimentStatus', _MONITOR),
)}

EXPANDED_TOPICS = (MEASUREMENT, TRUTH, COMMAND, DIAGNOSTICS)
"""Per-step topics: the loop's own two, and the two a replay expands the sample blocks into."""


RECORDABLE_TOPICS = tuple(name for name in TOPICS if name != RECORDER_STATUS)
"""What the recorder can record: also the per-step topics (of a replay, say)."""


def subscribe(node, topic: str, message_type, callback, raw: bool = False):
    """A subscription of ``node`` to suite topic ``topic`` (its QoS, under the node's
    namespace: :func:`~pos_common.topic_names.relative_name`)."""
    return node.create_subscription(message_type, relative_name(topic), callback,
                                    TOPICS[topic].qos, raw=raw)

"""The suite's topics: name, message type and QoS, defined once.

Everything the recorder must keep is RELIABLE with KEEP_ALL history (nothing it records may
be dropped by a full history). Lockstep topics are VOLATILE: the orchestrator makes sure
every reader is matched before the first step. Status and events are TRANSIENT_LOCAL so a
start signal or an error is not missed by a reader that matched late.
"""

from dataclasses import dataclass
from typing import Dict

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from pos_common.topic_names import (CLOCK, COMMAND, DIAGNOSTICS, EVENTS, MEASUREMENT,
                                    RECORDER_STATUS, REFERENCE, STATUS, TRUTH)

__all__ = [
    'TopicSpec', 'TOPICS', 'RECORDED_TOPICS',
    'MEASUREMENT', 'COMMAND', 'TRUTH', 'REFERENCE', 'DIAGNOSTICS', 'STATUS', 'EVENTS',
    'CLOCK', 'RECORDER_STATUS',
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
    TopicSpec(CLOCK, 'rosgraph_msgs/msg/Clock', _LOCKSTEP),
    TopicSpec(STATUS, 'pos_pointing_msgs/msg/ExperimentStatus', _LATCHED),
    TopicSpec(EVENTS, 'pos_pointing_msgs/msg/Event', _LATCHED),
    # The recorder's own progress: for monitoring, not itself recorded.
    TopicSpec(RECORDER_STATUS, 'pos_pointing_msgs/msg/ExperimentStatus', _MONITOR),
)}

RECORDED_TOPICS = tuple(name for name in TOPICS if name != RECORDER_STATUS)

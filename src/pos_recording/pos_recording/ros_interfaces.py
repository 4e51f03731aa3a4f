"""What the recorder and the replay node share on the ROS side: message classes by type
name, and QoS profiles in the names rosbag2 stores them under (``offered_qos_profiles``)."""

import importlib
from typing import Dict

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from pos_recording.bag import qos_to_yaml

__all__ = ['message_class', 'offered_qos_yaml', 'qos_profile']

# rclpy's QoS policies by their rosbag2 names, and back.
_HISTORY_NAMES = {HistoryPolicy.KEEP_ALL: 'keep_all', HistoryPolicy.KEEP_LAST: 'keep_last'}
_RELIABILITY_NAMES = {ReliabilityPolicy.RELIABLE: 'reliable',
                      ReliabilityPolicy.BEST_EFFORT: 'best_effort'}
_DURABILITY_NAMES = {DurabilityPolicy.VOLATILE: 'volatile',
                     DurabilityPolicy.TRANSIENT_LOCAL: 'transient_local'}
_HISTORY = {name: policy for policy, name in _HISTORY_NAMES.items()}
_RELIABILITY = {name: policy for policy, name in _RELIABILITY_NAMES.items()}
_DURABILITY = {name: policy for policy, name in _DURABILITY_NAMES.items()}


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def offered_qos_yaml(qos: QoSProfile) -> str:
    """``offered_qos_profiles`` text of one writer with profile ``qos``, as rosbag2 writes it."""
    return qos_to_yaml(_HISTORY_NAMES[qos.history], qos.depth,
                       _RELIABILITY_NAMES[qos.reliability], _DURABILITY_NAMES[qos.durability])


def qos_profile(profile: Dict[str, object]) -> QoSProfile:
    """The QoSProfile of a profile read from ``offered_qos_profiles``
    (:func:`pos_recording.replay.qos_from_yaml`); unknown names fall back to keep all,
    reliable, volatile."""
    history = _HISTORY.get(profile['history'], HistoryPolicy.KEEP_ALL)
    return QoSProfile(history=history, depth=max(1, int(profile['depth'] or 1)),
                      reliability=_RELIABILITY.get(profile['reliability'],
                                                   ReliabilityPolicy.RELIABLE),
                      durability=_DURABILITY.get(profile['durability'],
                                                 DurabilityPolicy.VOLATILE))

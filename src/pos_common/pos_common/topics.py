"""The suite's topics: name, message type and QoS, defined once.

Every topic is RELIABLE. Lockstep topics are VOLATILE: the start gate makes sure every reader
is matched before the first step. Status and events are TRANSIENT_LOCAL so a start signal or
an error is not missed by a reader that matched late.

Writers keep a bounded history (KEEP_LAST), readers keep all (KEEP_ALL: ``reader_qos``).
What a reader that does not keep up does to a writer was measured on the pinned Jazzy wheels
(rmw_fastrtps_cpp 8.4.3, Fast DDS 2.14.5), one writer process and one reader process on
this host, a reader that takes nothing:

- A KEEP_ALL writer stops: its reader's KEEP_ALL history takes 5,000 samples (Fast DDS's
  default ``max_samples``), the writer keeps 5,000 more unacknowledged, and from the
  10,001st each ``publish()`` blocks 100 ms (``max_blocking_time``) and fails, "cannot
  publish data". So a careless tool (a debugging script taking 50 messages a second, a
  process stopped in a debugger) killed a run near step 10,000
  (:func:`pos_common.publishing.publish_with_retry` gave up after 5 s).
- A KEEP_LAST writer never waits: 30,000 publishes past a reader that takes nothing, no
  refusal, at depth 1 to 1,000 in 1.1-1.5 s (1.2-2.0 s with a reader that keeps up). The
  stalled reader loses what fell out of the writer's history (its own affair); the
  writer's memory is bounded by ``depth`` samples. A VOLATILE writer drops what every
  reader acknowledged (300 kB samples: the same peak memory at depth 1 and 100), a
  TRANSIENT_LOCAL one keeps ``depth`` for late joiners.
- The writer's ``depth`` is also what a reader of the run can fall behind by in delivery
  and still be repaired: in a burst of 300 samples of 300 kB at full speed, a keep-all
  reader with room got 96 at depth 1, 85 at depth 10 and all 300 from a KEEP_ALL writer;
  300 kB samples at 50 a second, depth 1: one lost, depth 100: none. A reader's own
  KEEP_ALL history (5,000 samples) holds what its process has not yet taken, so the
  recorder's executor may lag by that much, plus ``depth``, before anything is lost (one
  that took nothing while 6,000 were written at depth 100 got 5,081 once it read).

Hence the depths below: per topic, many seconds of its traffic at the loop's ~3,000
steps/s. A reader of the run falling further behind loses messages, and the recording's
per-topic count check (the orchestrator's LOST lines) turns that into a failed run, never a
silent gap; a foreign reader can no longer hold a writer back.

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
    'relative_name', 'keep_all', 'PER_STEP_DEPTH', 'CLOCK_DEPTH', 'REFERENCE_DEPTH',
    'SAMPLE_BLOCK_DEPTH', 'LATCHED_DEPTH',
]


PER_STEP_DEPTH = 1000
"""Writer history of the per-step topics [messages]. The loop has one message in flight
each way (the plant re-sends an unanswered measurement after 0.5 s, the controller repeats
its answer once): it needs 2. The rest is for a recorder asked to record them and a tool's
burst: 1,000 steps, 0.3 s of a run."""
CLOCK_DEPTH = 1000
"""Writer history of ``/clock`` (recorded; one every ``clock_every_steps`` = 10 steps)
[messages]: 10,000 steps, about 3 s of a run."""
REFERENCE_DEPTH = 1000
"""Writer history of ``/pos/reference`` [chunks]: the start-up burst of
``lookahead_steps / chunk_steps`` chunks (5 by default) and, after it, a few chunks a
second; 16 kB each at 1,000 steps, so at most 16 MB held for a reader that takes nothing."""
SAMPLE_BLOCK_DEPTH = 100
"""Writer history of the sample blocks [blocks]: 100,000 steps at the default 1,000 steps a
block, about 30 s of a run; 130-350 kB each (a PID controller's block to an MVSTC one), so
at most 35 MB held for a reader that takes nothing."""
LATCHED_DEPTH = 1000
"""Writer history of ``/pos/status`` and ``/pos/events`` [messages], kept for late joiners
(TRANSIENT_LOCAL): a node's statuses come at a few a second (heartbeats, progress), its
events rate-limited; well under 1 kB each."""


def _profile(depth: int, durability=DurabilityPolicy.VOLATILE) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


def keep_all(qos: QoSProfile) -> QoSProfile:
    """``qos`` with a KEEP_ALL history: the suite's readers (a message from the run's own
    writers is never overwritten by a stranger's before it is taken), and writers that
    must be paced by their readers instead of ever dropping (a replay, a benchmark feed)."""
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=qos.reliability,
                      durability=qos.durability)


_PER_STEP = _profile(PER_STEP_DEPTH)
_LATCHED = _profile(LATCHED_DEPTH, DurabilityPolicy.TRANSIENT_LOCAL)
_MONITOR = _profile(10)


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
        Profile of its writers (what a recording stores as offered); its readers use
        ``reader_qos``.
    """

    name: str
    type_name: str
    qos: QoSProfile

    @property
    def reader_qos(self) -> QoSProfile:
        """Profile of its readers: ``qos`` keeping all (:func:`keep_all`)."""
        return keep_all(self.qos)


TOPICS: Dict[str, TopicSpec] = {spec.name: spec for spec in (
    TopicSpec(MEASUREMENT, 'pos_pointing_msgs/msg/TiltMeasurement', _PER_STEP),
    TopicSpec(COMMAND, 'pos_pointing_msgs/msg/DriveCommand', _PER_STEP),
    TopicSpec(TRUTH, 'pos_pointing_msgs/msg/PlantTruth', _PER_STEP),
    TopicSpec(REFERENCE, 'pos_pointing_msgs/msg/ReferenceChunk', _profile(REFERENCE_DEPTH)),
    TopicSpec(DIAGNOSTICS, 'pos_pointing_msgs/msg/ControllerDiagnostics', _PER_STEP),
    TopicSpec(PLANT_SAMPLES, 'pos_pointing_msgs/msg/PlantSamples',
              _profile(SAMPLE_BLOCK_DEPTH)),
    TopicSpec(CONTROLLER_SAMPLES, 'pos_pointing_msgs/msg/ControllerSamples',
              _profile(SAMPLE_BLOCK_DEPTH)),
    TopicSpec(CLOCK, 'rosgraph_msgs/msg/Clock', _profile(CLOCK_DEPTH)),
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
    namespace: :func:`~pos_common.topic_names.relative_name`), keeping all."""
    return node.create_subscription(message_type, relative_name(topic), callback,
                                    TOPICS[topic].reader_qos, raw=raw)

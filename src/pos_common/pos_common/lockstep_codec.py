"""CDR of the two per-step lockstep messages, encoded and decoded with ``struct`` (ROS-free).

The plant and the controller exchange one TiltMeasurement and one DriveCommand per step,
and at thousands of steps per second rclpy's conversion of a Python message object to its
C form and back costs more than the transport itself (``make bench`` shows both). So the
two nodes publish these messages pre-serialized and subscribe to them raw, with this codec:
what goes on the wire is the standard CDR of ``pos_pointing_msgs`` (any ROS tool, the
recorder and ``ros2 topic echo`` read it as usual), and ``test/test_lockstep_codec.py``
checks the codec against rclpy's own serializer both ways.

Layout (XCDR1, little endian, after the 4-byte encapsulation header; alignment counted from
the end of that header): ``builtin_interfaces/Time`` (int32 sec, uint32 nanosec), the
``frame_id`` string (uint32 length with the terminating NUL, the bytes, NUL), then the
fields in definition order, each aligned to its own size.
"""

import struct
from typing import NamedTuple, Optional

__all__ = ['Measurement', 'Command', 'encode_measurement', 'decode_measurement',
           'encode_command', 'decode_command', 'run_token_of', 'TOKEN_AFTER_HEADER']

TOKEN_AFTER_HEADER = frozenset({
    'pos_pointing_msgs/msg/TiltMeasurement', 'pos_pointing_msgs/msg/DriveCommand',
    'pos_pointing_msgs/msg/ExperimentStatus', 'pos_pointing_msgs/msg/Event',
    'pos_pointing_msgs/msg/PlantSamples', 'pos_pointing_msgs/msg/ControllerSamples',
    'pos_pointing_msgs/msg/ReferenceChunk'})
"""The suite's message types whose first field after the header is ``uint64 run_token``."""

_ENCAPSULATION = b'\x00\x01\x00\x00'     # CDR, little endian
_STAMP = struct.Struct('<iI')
_LENGTH = struct.Struct('<I')
_MEASUREMENT_FIELDS = struct.Struct('<QQdd')        # run_token, step, theta_x, theta_y
_COMMAND_FIELDS = struct.Struct('<QQdd??B')         # run_token, step, u_x, u_y, sat x, y, source
# Our own messages have an empty frame_id: length 1 (the NUL) ends at offset 13; the first
# 8-byte field starts at 16.
_FIXED_HEADER = _STAMP.size + _LENGTH.size + 1
_FIELDS_AT = 16


class Measurement(NamedTuple):
    """A decoded TiltMeasurement: stamp, run token, step k, measured tilt [rad]."""

    sec: int
    nanosec: int
    run_token: int
    step: int
    theta_x_rad: float
    theta_y_rad: float


class Command(NamedTuple):
    """A decoded DriveCommand: stamp, run token, step k, u [V], saturation, source."""

    sec: int
    nanosec: int
    run_token: int
    step: int
    u_x_v: float
    u_y_v: float
    saturated_x: bool
    saturated_y: bool
    source: int


def _header(sec: int, nanosec: int) -> bytes:
    return (_ENCAPSULATION + _STAMP.pack(sec, nanosec) + _LENGTH.pack(1)
            + b'\x00' * (_FIELDS_AT - _FIXED_HEADER + 1))


def encode_measurement(sec: int, nanosec: int, run_token: int, step: int,
                       theta_x_rad: float, theta_y_rad: float) -> bytes:
    """The serialized TiltMeasurement (empty frame_id)."""
    return _header(sec, nanosec) + _MEASUREMENT_FIELDS.pack(run_token, step, theta_x_rad,
                                                            theta_y_rad)


def encode_command(sec: int, nanosec: int, run_token: int, step: int, u_x_v: float,
                   u_y_v: float, saturated_x: bool, saturated_y: bool, source: int) -> bytes:
    """The serialized DriveCommand (empty frame_id)."""
    return _header(sec, nanosec) + _COMMAND_FIELDS.pack(run_token, step, u_x_v, u_y_v,
                                                        saturated_x, saturated_y, source)


def _fields_offset(data: bytes) -> Optional[int]:
    """Offset of the first field after the header in ``data``, or None if malformed."""
    if len(data) < 4 + _FIXED_HEADER or data[1] != 1:
        return None   # too short, or not little-endian CDR
    (length,) = _LENGTH.unpack_from(data, 4 + _STAMP.size)
    end = _STAMP.size + _LENGTH.size + length         # relative to the payload start
    return 4 + ((end + 7) & ~7)


def decode_measurement(data: bytes) -> Optional[Measurement]:
    """The TiltMeasurement in ``data`` (serialized), or None if it is not one."""
    at = _fields_offset(data)
    if at is None or len(data) < at + _MEASUREMENT_FIELDS.size:
        return None
    return Measurement(*_STAMP.unpack_from(data, 4),
                       *_MEASUREMENT_FIELDS.unpack_from(data, at))


def decode_command(data: bytes) -> Optional[Command]:
    """The DriveCommand in ``data`` (serialized), or None if it is not one."""
    at = _fields_offset(data)
    if at is None or len(data) < at + _COMMAND_FIELDS.size:
        return None
    return Command(*_STAMP.unpack_from(data, 4), *_COMMAND_FIELDS.unpack_from(data, at))


def run_token_of(data: bytes) -> Optional[int]:
    """The ``run_token`` of a serialized message of a ``TOKEN_AFTER_HEADER`` type (its first
    field after the header, whatever the frame_id), or None if the bytes are too short."""
    if len(data) < len(_ENCAPSULATION) + _FIXED_HEADER:
        return None
    body = memoryview(data)[len(_ENCAPSULATION):]
    (length,) = _LENGTH.unpack_from(body, _STAMP.size)
    end = _STAMP.size + _LENGTH.size + length
    at = (end + 7) // 8 * 8
    if len(body) < at + 8:
        return None
    return struct.unpack_from('<Q', body, at)[0]

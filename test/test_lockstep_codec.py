"""The lockstep codec against rclpy's own CDR serializer, both ways, on random messages."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from pos_common.lockstep_codec import (decode_command, decode_measurement, encode_command,
                                       encode_measurement)
from pos_pointing_msgs.msg import DriveCommand, TiltMeasurement

RNG = np.random.default_rng(11)


def _values(count):
    for _ in range(count):
        yield (int(RNG.integers(-2**31, 2**31)), int(RNG.integers(0, 10**9)),
               int(RNG.integers(0, 2**63)), int(RNG.integers(0, 2**63)),
               float(RNG.standard_normal() * 10.0 ** RNG.integers(-9, 3)),
               float(RNG.standard_normal() * 10.0 ** RNG.integers(-9, 3)))


@pytest.mark.parametrize('frame_id', ['', 'a', 'abc', 'stage_frame', 'x' * 37])
def test_if_rclpy_serializes_a_measurement_then_the_codec_decodes_the_same_values(frame_id):
    for sec, nanosec, token, step, x, y in _values(200):
        message = TiltMeasurement(run_token=token, step=step, theta_x_rad=x, theta_y_rad=y)
        message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
        message.header.frame_id = frame_id
        assert decode_measurement(serialize_message(message)) == (sec, nanosec, token, step,
                                                                  x, y)


@pytest.mark.parametrize('frame_id', ['', 'b', 'ab', 'cmd' * 9])
def test_if_rclpy_serializes_a_command_then_the_codec_decodes_the_same_values(frame_id):
    for sec, nanosec, token, step, x, y in _values(200):
        saturated = tuple(bool(b) for b in RNG.integers(0, 2, 2))
        source = int(RNG.integers(0, 3))
        message = DriveCommand(run_token=token, step=step, u_x_v=x, u_y_v=y,
                               saturated_x=saturated[0], saturated_y=saturated[1],
                               source=source)
        message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
        message.header.frame_id = frame_id
        assert decode_command(serialize_message(message)) == (sec, nanosec, token, step, x,
                                                              y, *saturated, source)


def test_if_the_codec_encodes_then_rclpy_reads_the_same_messages():
    for sec, nanosec, token, step, x, y in _values(200):
        measurement = deserialize_message(encode_measurement(sec, nanosec, token, step, x, y),
                                          TiltMeasurement)
        assert (measurement.header.stamp.sec, measurement.header.stamp.nanosec,
                measurement.header.frame_id, measurement.run_token, measurement.step,
                measurement.theta_x_rad, measurement.theta_y_rad) == (
                    sec, nanosec, '', token, step, x, y)
        command = deserialize_message(encode_command(sec, nanosec, token, step, x, y, True,
                                                     False, 2), DriveCommand)
        assert (command.header.stamp.sec, command.header.stamp.nanosec, command.run_token,
                command.step, command.u_x_v, command.u_y_v, command.saturated_x,
                command.saturated_y, command.source) == (sec, nanosec, token, step, x, y,
                                                         True, False, 2)


@pytest.mark.parametrize('data', [b'', b'\x00\x01\x00\x00', b'\x00\x00\x00\x00' + bytes(60),
                                  encode_measurement(1, 2, 3, 4, 5.0, 6.0)[:40]])
def test_if_bytes_are_not_a_message_then_decoding_gives_none(data):
    assert decode_measurement(data) is None
    assert decode_command(data) is None


@pytest.mark.parametrize('frame_id', ['', 'a', 'abc', 'abcdefgh', 'x' * 13])
def test_if_a_message_has_its_token_after_the_header_then_run_token_of_reads_it(frame_id):
    """The recorder counts a run's messages by their token: read from the bytes rclpy
    serializes, whatever the frame_id's length (the field's alignment moves with it)."""
    from pos_common.lockstep_codec import TOKEN_AFTER_HEADER, run_token_of
    from pos_pointing_msgs.msg import Event, ExperimentStatus, PlantSamples, ReferenceChunk
    for message_class in (Event, ExperimentStatus, PlantSamples, ReferenceChunk):
        message = message_class(run_token=2**63 + 12345)
        message.header.frame_id = frame_id
        message.header.stamp.sec = 7
        assert f'pos_pointing_msgs/msg/{message_class.__name__}' in TOKEN_AFTER_HEADER
        assert run_token_of(serialize_message(message)) == 2**63 + 12345
    assert run_token_of(b'\x00\x01\x00\x00\x00') is None

"""The remote stage's compiled clock (pos_realtime.stage_clock) in-process, against the plant.

A :class:`RemoteStageServer` runs in a thread of the test (its clock compiled, without the
GIL) with small pieces of record, short blocks and a plant drawing its sensor noise in
small pieces, so that every hand-over of the clock to Python happens many times: a block
ended, the noise run out, the record's piece full, and a catch-up of many periods (the
client holds the GIL for 5 ms now and then, shorter than the switch interval: a hand-over
then waits for it, and the stage, woken late by tens of periods, advances by each of them,
holding its drive). A client drives it from Python with a drive that changes with each
sample's step. The oracle is the plant stepped from Python
(:meth:`StagePlant.advance`) with the drive the stage says it held over each period: its
true and measured tilt equal the record's at every step, bit for bit (the same compiled
step, the same noise stream), whatever cuts the clock made; and every sample the client got
carries the record's values of its step. No timed assertion.
"""

import sys
import threading
import time

import numpy as np
import pytest

from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import StagePlant, plant_config
from pos_realtime.remote_stage import RemoteStageServer, _bind
from pos_realtime.remote_client import RemoteStageClient
from pos_realtime.stage_protocol import SAMPLE_WORDS, StageOptions

TS = 1e-4


def _config(seed: int):
    values = dict(PLANT_PARAMETERS.defaults(), sensor_noise_rms_m=2e-9)
    return plant_config(values, TS, seed)


class _SmallPieces(RemoteStageServer):
    BLOCK_S = 37 * TS / 2.0         # 37 periods at pace 2, 18 at pace 1
    RECORD_PIECE = 101
    NOISE_AHEAD_S = 0.001


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_the_stages_record_is_the_plant_stepped_with_the_drive_it_held(seed):
    config = _config(seed)
    steps = 4000
    server = _SmallPieces(config, _bind('127.0.0.1', 0, False),
                          StageOptions(period_s=TS, pace=2.0, steps=steps))
    server.plant = StagePlant(config, noise_rows=53)          # noise out every 53 steps
    address = server.sock.getsockname()
    result = {}
    thread = threading.Thread(target=lambda: result.update(server.run()))
    thread.start()
    client = RemoteStageClient(address, TS, timeout_s=5.0)
    samples, interval, held = [], sys.getswitchinterval(), 0
    sys.setswitchinterval(0.05)
    try:
        while True:
            y = client.read()
            samples.append((client.step, y.copy(), client.sample))
            phase = client.step % 200
            client.write((0.02 * phase - 2.0, 1.0 if phase < 100 else -1.5))
            if client.step >= steps - 1:
                break
            if client.step // 600 > held:       # the GIL held 5 ms (Python running)
                held, end = client.step // 600, time.perf_counter() + 0.005
                while time.perf_counter() < end:
                    pass
    finally:
        sys.setswitchinterval(interval)
        thread.join(timeout=60)
        client.close()
        server.sock.close()
    assert not thread.is_alive() and result['steps'] == steps
    drive = result['drive_v']
    assert result['commands'] > 10 and np.count_nonzero(np.diff(drive[:, 0])) > 5
    # Late by several periods at least once (else this test does not test the catch-up):
    assert np.max(result['lateness_ns']) > 3 * server.clock[0]['period_ns']
    oracle = StagePlant(config)
    truth, measured = np.empty((steps, 2)), np.empty((steps, 2))
    for k in range(steps):
        if k > 0:
            oracle.advance(drive[k])
        truth[k], measured[k] = oracle.shown['theta'], oracle.shown['measured']
    assert np.array_equal(truth, result['truth_rad'])
    assert np.array_equal(measured, result['measured_rad'])
    assert np.all(np.diff(result['commands_so_far']) >= 0)
    for step, y, sample in samples:
        assert np.array_equal(y, result['measured_rad'][step])
        assert sample[5:7] == tuple(result['truth_rad'][step])
        assert sample[7:9] == tuple(drive[step])
    assert len(samples[0][2]) == SAMPLE_WORDS


def test_a_stop_ramps_the_held_drive_to_zero_then_ends():
    """Stopped (as by SIGTERM) while driven: the drive ramps at the set rate from the stop's
    step, the clock ends once it is at 0 V, and the record says where."""
    config = _config(4)
    ramp_v_per_s = 2000.0
    server = _SmallPieces(config, _bind('127.0.0.1', 0, False),
                          StageOptions(period_s=TS, pace=1.0, ramp_v_per_s=ramp_v_per_s))
    result = {}
    thread = threading.Thread(target=lambda: result.update(server.run()))
    thread.start()
    client = RemoteStageClient(server.sock.getsockname(), TS, timeout_s=5.0)
    try:
        for _ in range(300):
            client.read()
            client.write((3.0, -2.0))
        server.stop()
        thread.join(timeout=60)
    finally:
        client.close()
        server.sock.close()
    assert not thread.is_alive()
    drive, stop = result['drive_v'], result['stop_step']
    assert stop > 0 and np.array_equal(drive[stop - 1], [3.0, -2.0])
    change = ramp_v_per_s * TS
    after = drive[stop:]
    assert np.all(np.abs(np.diff(np.vstack([drive[stop - 1], after]), axis=0)) <= change + 1e-12)
    ramp_steps = int(np.ceil(3.0 / change - 1e-9))
    assert np.all(np.abs(after[:ramp_steps - 1, 0]) > 0)
    assert not after[ramp_steps:].any()           # (one more step: rounding of the sum)
    assert np.array_equal(after[-1], [0.0, 0.0])

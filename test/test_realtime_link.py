"""The compiled link to the remote stage (pos_realtime.remote_link) against real remote_stage
processes on the loopback, ROS-free.

Known answers: the stage runs the same plant (same parameters, same seed) as the
in-process simulation, so every step whose command reached the stage before its next
boundary (its own record says so: the commands applied before it advanced) has the true
tilt of the lockstep simulation bit for bit; the stage dropping 5 % of the commands by a
seeded draw trips ``link_loss`` at the end of the first window that lost more than 1 %;
a stage that dies trips ``link_loss`` at the step whose sample never came, and the safety
step's shaped ramp takes the drive to 0 V. Each process is ended by its PID in a finally.
"""

import re

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix

from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_controller.safety import SAFETY_CAUSES, default_safety, safety_trip
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import StagePlant, plant_config
from pos_realtime.loop import PLANT_COLUMNS
from pos_realtime.remote_link import (LOST_PACKETS, LOST_TIMEOUT, SENT_RING_STEPS, RemoteLink,
                                      run_linked)
from pos_simulation.simulation import simulate
from pos_trajectory.shapes import Ellipse

TS = 1e-4
SEED = 3
ROW = sum(width for _, width in PLANT_COLUMNS)


def _stage(*args):
    import subprocess
    process = subprocess.Popen(
        [f"{get_package_prefix('pos_realtime')}/lib/pos_realtime/remote_stage", '--port', '0',
         '--seed', str(SEED), *map(str, args)], stdout=subprocess.PIPE, text=True)
    line = process.stdout.readline()
    assert line.startswith('remote_stage: listening on 127.0.0.1:'), line
    return process, ('127.0.0.1', int(line.rsplit(':', 1)[1]))


def _end(process):
    if process.poll() is None:
        process.kill()
    process.wait(timeout=10)
    process.stdout.close()


def _link(address, **kwargs):
    plant = StagePlant(plant_config(PLANT_PARAMETERS.defaults(), TS, SEED))
    return RemoteLink(address, TS, ROW + len(plant.state.hysteresis), **kwargs), plant


def _pid():
    return make_control_law(dict(PARAMETERS.defaults(), control_law='pid'), TS)


CIRCLE = Ellipse(600e-6, 600e-6, 1.0, 0.0)
"""The paper's circle (600 µrad, 1 Hz)."""


def _circle(steps):
    return np.column_stack(CIRCLE.sample(np.arange(steps + 1) * TS))


def test_if_the_loop_runs_over_the_link_then_each_row_is_the_stages_and_its_plant_is_ours(
        tmp_path):
    """The PID on the circle over the link for 3000 steps of the stage's clock. Known
    answers: the stage's record (its report) replayed on our plant of the same parameters
    and seed with the drive it held gives its true tilt bit for bit (the stage is the
    simulator); every row the loop recorded is the stage's row of that step (its sample
    came) or the one before it held (skipped); the drive the stage held at each step is a
    drive the loop sent; where every command reached the stage before its next boundary and
    every sample the loop before its deadline, from the start (a prefix, as long as the
    machine's load allows), the run is the lockstep run bit for bit."""
    steps = 3000
    report = tmp_path / 'stage.npz'
    process, address = _stage('--report', report, '--link-timeout-s', 1)
    try:
        link, plant = _link(address, timeout_s=2.0)
        try:
            run = run_linked(link, _pid(), _circle(steps), steps, row_width_plant=plant.state)
        finally:
            link.close()
        process.terminate()                           # SIGTERM: it ramps, reports, ends
        assert process.wait(timeout=30) == 0
    finally:
        _end(process)
    assert run.lost_text is None and len(run.u) == steps
    record = np.load(report)
    truth, drive = record['truth_rad'], record['drive_v']
    ours = StagePlant(plant_config(PLANT_PARAMETERS.defaults(), TS, SEED))
    np.testing.assert_array_equal(ours.simulate(drive[1:]), truth[:-1])
    fresh = np.all(run.truth == truth[:steps], axis=1)
    held = np.concatenate([[False], np.all(run.truth[1:] == run.truth[:-1], axis=1)])
    assert np.all(fresh | held) and fresh.sum() >= steps - run.skipped
    # The loop's own I/O latency: the sample received to the command sent, one clock reading
    # with the missed flag (a skipped step, its row held, is missed whatever its stamps).
    assert np.all(run.io_latency_ns > 0)
    over = run.lateness_ns + run.io_latency_ns > 100_000
    assert np.array_equal(run.missed[~held], over[~held])
    sent = {tuple(u) for u in run.u} | {(0.0, 0.0)}
    assert all(tuple(d) in sent for d in drive[:steps])
    # In time: every command reached the stage before its next boundary, and every sample
    # reached the loop before its deadline (a held row is the loop's, not the stage's: a
    # sample late on a loaded machine breaks the prefix as a late command does).
    applied = (record['commands_so_far'][:steps] == np.arange(steps)) & fresh
    in_time = steps if applied.all() else int(np.argmin(applied))
    lockstep = simulate(plant_config(PLANT_PARAMETERS.defaults(), TS, SEED), _pid(), CIRCLE,
                        steps * TS)
    np.testing.assert_array_equal(run.truth[:in_time], lockstep.truth_rad[:in_time])
    np.testing.assert_array_equal(run.u[:in_time - 1], lockstep.u_v[:in_time - 1])
    # The stage's stop ramps what it holds to 0 V.
    assert not drive[-1].any() and int(record['stop_step']) >= steps


@pytest.mark.parametrize('ring, window', [(SENT_RING_STEPS, 1000), (1024, 2000)])
def test_if_the_stage_drops_5_percent_of_the_commands_then_the_link_watchdog_trips(ring,
                                                                                   window):
    """Also with the commands-sent count in a ring of 1024 steps, wrapped before the first
    loss window ends (the count is read at the step the stage last answered, a few steps
    behind the loop)."""
    process, address = _stage('--drop-fraction', 0.05, '--fault-seed', 11,
                              '--link-timeout-s', 1)
    try:
        link, plant = _link(address, timeout_s=2.0, max_loss_fraction=0.01,
                            loss_window_steps=window)
        link.sent_cum = np.zeros(ring, dtype=np.int64)
        law = _pid()
        safety = default_safety(law, TS, enabled=False)
        try:
            run = run_linked(link, law, _circle(5000), 5000, safety=safety,
                             row_width_plant=plant.state)
        finally:
            link.close()
    finally:
        _end(process)
    found = safety_trip(safety, TS)
    assert found.cause == SAFETY_CAUSES[7] and found.done       # link_loss, ramp done
    assert link.lost == LOST_PACKETS
    # The seeded draw drops 5 % of the commands the stage receives: in the first window
    # (a command per step whose sample the loop saw) far more than the 1 % allowed.
    assert found.step == window
    lost, sent = re.search(r'(\d+) of the (\d+) commands of the last', run.lost_text).groups()
    assert 0.02 * window < int(lost) < 0.08 * window and int(sent) <= window
    assert (f'commands of the last {window} steps did not reach the stage (allowed 1.00%) at '
            f'step {window}' in run.lost_text)
    assert np.all(run.u[-1] == 0.0) and len(run.u) - 1 - found.step <= 25


def test_if_the_stage_dies_then_the_loop_trips_link_loss_and_ramps_to_zero():
    # The stage's own link watchdog long: on a loaded machine the loop in this process can
    # fall silent for longer than the default, and the stage's watchdog then reports first
    # (LOST_STAGE_WATCHDOG); this test is the stage dying.
    process, address = _stage('--die-at-step', 2000, '--link-timeout-s', 5.0)
    try:
        link, plant = _link(address, timeout_s=0.1)
        law = _pid()
        safety = default_safety(law, TS, enabled=False)
        try:
            run = run_linked(link, law, _circle(5000), 5000, safety=safety,
                             row_width_plant=plant.state)
        finally:
            link.close()
        assert process.wait(timeout=30) == 3               # remote_stage.DIE_STATUS
    finally:
        _end(process)
    # The trip is at the step after the last sample the stage sent: 2000, or before it when
    # the stage, late, was catching up several steps at once when it died (it sends the
    # newest sample of those only).
    found = safety_trip(safety, TS)
    assert found.cause == 'link_loss' and 1000 < found.step <= 2000
    assert link.lost == LOST_TIMEOUT
    assert (f'no sample for step {found.step} within 0.1 s of its deadline'
            in run.lost_text)
    # The shaped ramp (as test_loop_node's): at 0 V within 25 steps, bounded steps.
    u = run.u
    assert np.all(u[-1] == 0.0) and len(u) - 1 - found.step <= 25
    ramp = u[found.step - 1:]
    assert np.all(np.max(np.abs(np.diff(ramp, axis=0)), axis=0)
                  <= 0.0786 * np.abs(u[found.step - 1]) + 1e-15)
    assert run.missed[found.step:].all()                  # no sample: each step missed


@pytest.mark.parametrize('address, message', [
    (('10.0.0.1', 5000), "parameter 'remote.host' = '10.0.0.1': must be a loopback"),
    (('localhost', 5000), "parameter 'remote.host' = 'localhost': must be a loopback"),
    (('127.0.0.1', 0), "parameter 'remote.port' = 0: must be in [1, 65535]"),
])
def test_if_the_address_is_bad_then_one_line_names_it(address, message):
    from pos_common.errors import ConfigError
    with pytest.raises(ConfigError) as error:
        RemoteLink(address, TS, ROW)
    assert message in str(error.value) and '\n' not in str(error.value)

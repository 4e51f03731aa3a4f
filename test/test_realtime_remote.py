"""The remote stage (pos_realtime.remote_stage) through real processes on the loopback.

The installed ``remote_stage`` runs on its own clock; a client drives it at a constant
drive, the stage drops 20 % of the commands by a seeded draw, the client stops sending and
watches the stage's samples until they show 0 V, then ends it (SIGTERM): the stage's record
shows the drive held while commands came, the dropped commands counted exactly as the seeded
draw says, and its own watchdog ramping the drive to 0 V at the configured rate once the
link timed out. A stage told to die ends with its status and the client says the link is
lost. Bad input: one line naming the value, status 2, no process left. Each process is
ended by its PID in a finally; no timed assertion (the stage's lateness depends on the
machine: its structure only).
"""

import math
import subprocess

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix

from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_realtime.deadline import longest_run
from pos_realtime.remote_stage import DIE_STATUS, LinkLost, RemoteStageClient, main, run_remote

TS = 1e-4


def _executable() -> str:
    return f"{get_package_prefix('pos_realtime')}/lib/pos_realtime/remote_stage"


RAMP_V_PER_S, LINK_TIMEOUT_S = 200.0, 0.2
STAGES = {
    'watchdog': ['--link-timeout-s', LINK_TIMEOUT_S, '--ramp-v-per-s', RAMP_V_PER_S,
                 '--drop-fraction', 0.2, '--fault-seed', 7],
    'die': ['--die-at-step', 300],
    'delay': ['--delay-ms', 2, '--delay-at-step', 300, '--delay-steps', 5,
              '--link-timeout-s', 0.5],
}
"""The stages the tests drive: started together (each waits for its client's hello before
its clock starts), so their start-up (imports, the plant) overlaps."""


class _Stage:
    """A remote_stage process; its port read from its first line (:meth:`listen`)."""

    def __init__(self, *args):
        self.process = subprocess.Popen([_executable(), '--port', '0', *map(str, args)],
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True)
        self.address = None

    def listen(self):
        line = self.process.stdout.readline()
        assert line.startswith('remote_stage: listening on 127.0.0.1:'), (
            line + self.process.stderr.read())
        self.address = ('127.0.0.1', int(line.rsplit(':', 1)[1]))

    def end(self):
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(timeout=10)
        self.process.stdout.close()
        self.process.stderr.close()


@pytest.fixture(scope='module')
def stages(tmp_path_factory):
    """The STAGES, each a running process, ended by its PID after the module's tests;
    the watchdog stage's report in ``stages['report']``."""
    report = tmp_path_factory.mktemp('remote_stage') / 'stage.npz'
    started = {}
    try:
        for name, args in STAGES.items():
            extra = ['--report', report] if name == 'watchdog' else []
            started[name] = _Stage(*args, *extra)
        for stage in started.values():
            stage.listen()
        yield dict(started, report=report)
    finally:
        for stage in started.values():
            stage.end()


def test_if_the_client_stops_sending_then_the_stages_watchdog_ramps_the_drive_to_zero(
        stages):
    ramp, drive, sent = RAMP_V_PER_S, (2.0, -1.0), 1000
    stage, report = stages['watchdog'], stages['report']
    client = RemoteStageClient(stage.address, TS, timeout_s=2.0)
    try:
        for _ in range(sent):
            client.read()
            client.write(drive)
        # Then silence: the stage's samples tell when its watchdog has the drive at 0 V.
        while not (client.sample[-1] >= 0 and client.sample[7] == client.sample[8] == 0.0):
            client.read()
    finally:
        client.close()
    stage.process.terminate()                       # SIGTERM: the stage ends and reports
    assert stage.process.wait(timeout=30) == 0
    summary = stage.process.stdout.read().strip().splitlines()
    assert len(summary) == 1 and summary[0].startswith('remote_stage: ')
    record = np.load(report)
    # Every command arrived (loopback); the seeded draw, one per command, dropped these.
    dropped = int(np.count_nonzero(np.random.default_rng(7).random(sent) < 0.2))
    assert (int(record['dropped']), int(record['commands'])) == (dropped, sent - dropped)
    drive_v, commands = record['drive_v'], record['commands_so_far']
    first = int(np.argmax(commands > 0))            # the step the first command was taken
    last = int(np.argmax(commands == commands[-1]))  # ... and the last
    trip = int(record['watchdog_step'])
    assert 0 < first < last < trip
    # Held while commands came (the drive over the period before step k is row k).
    assert np.array_equal(drive_v[first:trip], np.tile(drive, (trip - first, 1)))
    # Then ramped at the bounded rate, every step, to exactly 0 V, and held there.
    change = ramp * TS
    ramp_steps = math.ceil(max(abs(d) for d in drive) / change - 1e-9)
    after = drive_v[trip:]
    steps_down = np.abs(np.diff(np.vstack([drive_v[trip - 1], after]), axis=0))
    assert np.all(steps_down <= change + 1e-12)
    assert np.all(np.abs(after[:ramp_steps - 1, 0]) > 0)
    assert not after[ramp_steps:].any()           # (one more step: rounding of the sum)
    steps = int(record['steps'])
    assert record['lateness_ns'].shape == (steps,) and np.all(record['lateness_ns'] >= 0)


def test_if_the_stage_dies_then_it_exits_with_its_status_and_the_client_loses_the_link(
        stages):
    stage = stages['die']
    client = RemoteStageClient(stage.address, TS, timeout_s=0.5)
    try:
        with pytest.raises(LinkLost, match='no sample after step'):
            while True:
                client.read()
                client.write((0.0, 0.0))
    finally:
        client.close()
    assert stage.process.wait(timeout=30) == DIE_STATUS
    assert client.step < 300


def test_if_the_stages_samples_are_delayed_for_a_burst_then_those_steps_are_missed(stages):
    """The samples of stage steps 300-304 held back 2 ms (and those queued behind them):
    the PID over the link gets none of steps 300-319 within its period (2 ms is 20
    periods), so each is missed, one run of at least 20; the loop reads steps before the
    burst and after it (stamped), and the stage's watchdog (0.5 s) does not trip."""
    stage = stages['delay']
    law = make_control_law(dict(PARAMETERS.defaults(), control_law='pid'), TS)
    client = RemoteStageClient(stage.address, TS, timeout_s=2.0)
    try:
        run = run_remote(client, law, np.zeros((2001, 2)), 2000)
    finally:
        client.close()
    assert run.first_step < 300
    burst = slice(300 - run.first_step, 320 - run.first_step)
    assert run.missed[burst].all() and longest_run(run.missed) >= 20
    stamped = run.lateness_ns != np.iinfo(np.int64).min
    assert stamped[:burst.start].any() and stamped[burst.stop:].any()
    assert np.isfinite(run.u[stamped]).all() and np.isnan(run.u[~stamped]).all()
    assert client.sample[-1] == -1                  # the stage's watchdog step: none


@pytest.mark.parametrize('argv, message', [
    (['--drop-fraction', '1.5'], 'drop_fraction = 1.5: must be in [0, 1]'),
    (['--host', '0.0.0.0'], "host = '0.0.0.0': must be a loopback address"),
    (['--host', 'localhost'], "host = 'localhost': must be an IPv4 address"),
    (['--link-timeout-s', '0'], 'link_timeout_s = 0.0: must be > 0 s'),
    (['--period-s', 'abc'], "argument --period-s: invalid float value: 'abc'"),
    (['--realtime-priority', '100'], 'realtime_priority = 100: must be in [0, 99]'),
])
def test_if_the_input_is_bad_then_one_line_names_it_and_the_status_is_two(argv, message,
                                                                         capsys):
    try:
        status = main(argv)
    except SystemExit as exit_:          # argparse's own errors
        status = exit_.code
    assert status == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('remote_stage: ') and message in lines[0]

"""The remote stage: the simulated stage in its own process, on its own clock, over UDP.

Like a DAQ box or an EtherCAT drive, the stage (``remote_stage``,
:class:`RemoteStageServer`) keeps time itself (a period of Ts / ``--pace`` of wall time:
``--pace 0.1`` runs ten times slower than real time, the simulated stage's Ts unchanged),
from the moment its host (the client) says hello, as a DAQ task is started by its host: at
every period boundary t0 + k·Ts it applies the drive it holds (the last command received),
advances the simulated stage one step whether or not a command came, and sends the sample of
step k (its measured tilt) to the client. Woken late by several periods (a loaded machine),
it advances by each of them, holding the drive, and sends the newest sample only. Between
boundaries it blocks on receive with a timeout up to the next boundary (``select``, µs
resolution; no busy polling). Its link watchdog arms at the first command: a sample sent and
no command come for ``link_timeout_s`` after it (the stage's own stalls do not count: it
sent nothing meanwhile) → the held drive ramps to 0 V at ``ramp_v_per_s`` and stays there
(latched: later commands are counted, not applied), as a drive that lost its master does.

The client's side: :mod:`pos_realtime.remote_client` (from Python) and
:mod:`pos_realtime.remote_link` (compiled); the packets and the options:
:mod:`pos_realtime.stage_protocol`.

Fault injection, for tests: ``--delay-ms`` delays the samples of ``--delay-steps`` steps from
``--delay-at-step`` on; ``--drop-fraction`` drops that fraction of received commands
(a seeded draw per command: ``--fault-seed``); ``--die-at-step`` ends the process there
abruptly (exit status 3, no report), as a crash would.

On SIGTERM or SIGINT the stage first ramps its held drive to 0 V at ``ramp_v_per_s`` (as
its watchdog does; the step it began is ``stop_step``), then ends: a stage is never left
driven when its process is stopped. On ending (``--steps`` done, or stopped) the stage
writes ``--report`` (an ``.npz``: per step k the drive held over the period before it
(applied to reach step k), truth and measured tilt, the stage's own wake-up lateness, the
commands applied so far (``commands_so_far``); the counters, the watchdog's step and the
stop's) and one line to stdout.
"""

import argparse
import ipaddress
import math
import os
import select
import signal
import socket
import sys
import time
from collections import deque
from pathlib import Path
from typing import Optional, Sequence, Tuple

import numpy as np

from pos_common.errors import ConfigError
from pos_plant_sim.kernels import RECORDED_OUTPUTS
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import PlantConfig, StagePlant, plant_config, plant_config_from_file
from pos_realtime.clock import set_realtime_priority, set_timer_slack_ns
from pos_realtime.remote_client import RemoteRun, RemoteStageClient, run_remote
from pos_realtime.stage_protocol import (COMMAND, COMMAND_TAG, DIE_STATUS, HELLO, HELLO_TAG,
                                         SAMPLE, SAMPLE_TAG, SAMPLE_WORDS, STAGE_OPTION_NAMES,
                                         LinkLost, StageOptions, plant_row)

__all__ = ['RemoteStageServer', 'RemoteStageClient', 'StageOptions', 'LinkLost', 'run_remote',
           'RemoteRun', 'HELLO', 'COMMAND', 'SAMPLE', 'SAMPLE_WORDS', 'DIE_STATUS', 'main',
           'plant_row', 'STAGE_OPTION_NAMES']

class _RowWriter:
    """:func:`plant_row` of a plant's current step as bytes, fast enough for every period
    (views of its output record taken once: 4 µs a row instead of 40)."""

    def __init__(self, plant: StagePlant):
        out = plant.state.out
        self._views = [out[name].reshape(-1) for name, _ in RECORDED_OUTPUTS]
        self._views.append(plant.state.hysteresis)
        self._row = np.empty(sum(len(v) for v in self._views))

    def __call__(self) -> bytes:
        np.concatenate(self._views, out=self._row, casting='unsafe')
        return self._row.tobytes()


class RemoteStageServer:
    """The stage's side: ``config``'s simulated stage behind ``sock`` (bound, blocking
    mode off), on its own clock (:class:`StageOptions`)."""

    def __init__(self, config: PlantConfig, sock: socket.socket, options: StageOptions):
        self.plant, self.sock, self.options = StagePlant(config), sock, options
        self._row = _RowWriter(self.plant)
        self.u_limit_v = float(config.drive.u_limit_v)
        self.client: Optional[Tuple[str, int]] = None
        self.drive = np.zeros(2)
        self.commands = self.dropped = self.late = 0
        self.answered = -1
        self.watchdog_step = -1
        self._armed = False                 # a command has come
        self._unanswered_ns: Optional[int] = None   # a sample sent then, none answered since
        self._rng = np.random.default_rng(options.fault_seed)
        self._delayed: deque = deque()
        self._stop = False
        self.stop_step = -1
        self.step = 0
        self.t0_ns = 0

    def stop(self, *_):
        """Ramp the drive to 0 V, then end (a signal handler)."""
        self._stop = True

    def run(self):
        """Run until ``options.steps`` steps are done or :meth:`stop`; return the record
        (a dict of arrays and counters, see the module's docstring)."""
        o = self.options
        period = int(round(o.period_s / o.pace * 1e9))
        capacity = o.steps if o.steps else 1 << 16
        record = _Record(capacity)
        while self.client is None and not self._stop:      # started by its host's hello
            if select.select([self.sock], [], [], 0.1)[0]:
                self._drain(0)
        self.t0_ns = time.monotonic_ns() + period
        end = o.steps if o.steps else math.inf
        while self.step < end and not (self._stop and not self.drive.any()):
            k = self.step
            deadline = self.t0_ns + k * period
            self._receive_until(deadline, k)
            woke = time.monotonic_ns()
            # Every step whose deadline has passed is advanced now (a stage late by several
            # periods still moves by each of them, holding its drive); only the newest
            # sample goes out, as a DAQ's newest reading overwrites those not read.
            newest = int(min(max(k, (woke - self.t0_ns) // period), end - 1))
            for j in range(k, newest + 1):
                if j == o.die_at_step:
                    os._exit(DIE_STATUS)
                if j > 0:
                    self._watchdog(woke, o.period_s, j)
                    self.plant.advance(self.drive)
                record.add(j, self.plant.state.out[0], self.drive,
                           woke - (self.t0_ns + j * period), self.commands)
            self._send_sample(newest, self.t0_ns + newest * period, self.plant.state.out[0])
            self.step = newest + 1
        self._drain(self.step)      # the commands already sent count, though not applied
        return record.result(self)

    def _receive_until(self, deadline_ns: int, step: int) -> None:
        """Take commands until ``deadline_ns``, blocking in select (and send delayed
        samples when they are due). Whatever has arrived is taken even when the stage is
        late (a stage behind its clock would otherwise leave them queued until the socket
        overflows)."""
        while True:
            self._drain(step)
            now = time.monotonic_ns()
            while self._delayed and self._delayed[0][0] <= now:
                self._transmit(self._delayed.popleft()[1])
            if now >= deadline_ns:
                return
            wake = min(deadline_ns, self._delayed[0][0]) if self._delayed else deadline_ns
            select.select([self.sock], [], [], max(wake - now, 0) / 1e9)

    def _drain(self, step: int) -> None:
        while True:
            try:
                packet, address = self.sock.recvfrom(64)
            except BlockingIOError:
                return
            except ConnectionRefusedError:  # an ICMP error of an earlier send: keep time
                continue
            if len(packet) == HELLO.size and packet == HELLO_TAG:
                self.client = address
            elif len(packet) == COMMAND.size and packet[:4] == COMMAND_TAG:
                self._command(*COMMAND.unpack(packet)[1:], address, step)

    def _command(self, answers: int, u_x: float, u_y: float, address, step: int) -> None:
        if self.options.drop_fraction and self._rng.random() < self.options.drop_fraction:
            self.dropped += 1
            return
        self.client = address
        self.commands += 1
        self.answered = max(self.answered, answers)
        self._armed, self._unanswered_ns = True, None
        if answers < step - 1:      # the answer to a step before the one ending now
            self.late += 1
        if (self.watchdog_step >= 0 or self._stop
                or not (math.isfinite(u_x) and math.isfinite(u_y))):
            return      # latched at 0 V (or stopping); a non-finite command is not applied
        self.drive[:] = (min(max(u_x, -self.u_limit_v), self.u_limit_v),
                         min(max(u_y, -self.u_limit_v), self.u_limit_v))

    def _watchdog(self, now_ns: int, period_s: float, step: int) -> None:
        o = self.options
        # The time a sample has waited for an answer, not the time since the last command:
        # a stage that was itself preempted for longer than the timeout sent nothing that
        # could be answered meanwhile, and must not trip for its own stall.
        if (self.watchdog_step < 0 and self._armed and self._unanswered_ns is not None
                and now_ns - self._unanswered_ns > o.link_timeout_s * 1e9):
            self.watchdog_step = step
        if self._stop and self.stop_step < 0:
            self.stop_step = step
        if self.watchdog_step >= 0 or self.stop_step >= 0:
            change = o.ramp_v_per_s * period_s
            self.drive -= np.clip(self.drive, -change, change)

    def _send_sample(self, step: int, deadline: int, out) -> None:
        packet = SAMPLE.pack(SAMPLE_TAG, step, deadline, *out['measured'], *out['theta'],
                             *self.drive, self.commands, self.dropped, self.late,
                             self.answered, self.watchdog_step) + self._row()
        o = self.options
        if o.delay_ms > 0 and o.delay_at_step <= step < o.delay_at_step + o.delay_steps:
            self._delayed.append((time.monotonic_ns() + int(o.delay_ms * 1e6), packet))
        elif not self._delayed:
            self._transmit(packet)
        else:                       # keep the order behind the delayed ones
            self._delayed.append((self._delayed[-1][0], packet))

    def _transmit(self, packet: bytes) -> None:
        if self.client is not None:
            if self._unanswered_ns is None:
                self._unanswered_ns = time.monotonic_ns()
            try:
                self.sock.sendto(packet, self.client)
            except OSError:         # the client is gone (ICMP unreachable): keep time
                pass


class _Record:
    """The stage's per-step record, grown as it runs."""

    def __init__(self, capacity: int):
        self.rows = 0
        self.arrays = {name: np.zeros((capacity, 2)) for name in ('drive_v', 'truth_rad',
                                                                   'measured_rad')}
        self.arrays['lateness_ns'] = np.zeros(capacity, dtype=np.int64)
        self.arrays['commands_so_far'] = np.zeros(capacity, dtype=np.int64)

    def add(self, k, out, drive, lateness_ns, commands):
        if k >= len(self.arrays['lateness_ns']):
            self.arrays = {n: np.concatenate([a, np.zeros_like(a)]) for n, a in
                           self.arrays.items()}
        a = self.arrays
        a['drive_v'][k], a['truth_rad'][k], a['measured_rad'][k] = (drive, out['theta'],
                                                                    out['measured'])
        a['lateness_ns'][k], a['commands_so_far'][k] = lateness_ns, commands
        self.rows = k + 1

    def result(self, server: RemoteStageServer):
        result = {name: a[:self.rows].copy() for name, a in self.arrays.items()}
        result.update(steps=self.rows, commands=server.commands, dropped=server.dropped,
                      late=server.late, watchdog_step=server.watchdog_step,
                      stop_step=server.stop_step,
                      t0_ns=server.t0_ns, period_s=server.options.period_s)
        return result


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f'{self.prog}: error: {message}\n')


def _parser() -> argparse.ArgumentParser:
    p = _OneLineParser(prog='remote_stage', description=__doc__.split('\n\n')[0])
    p.add_argument('--host', default='127.0.0.1', help='address to bind (loopback only '
                   'unless --allow-non-loopback)')
    p.add_argument('--port', type=int, default=0, help='UDP port (0: any free one, printed)')
    p.add_argument('--allow-non-loopback', action='store_true')
    p.add_argument('--plant-params', type=Path, help='plant params file (default: defaults)')
    p.add_argument('--seed', type=int, default=0, help="the plant's seed")
    defaults = StageOptions()
    for name in STAGE_OPTION_NAMES:
        value = getattr(defaults, name)
        p.add_argument('--' + name.replace('_', '-'), type=type(value), default=value)
    p.add_argument('--report', type=Path, help='write the record here (.npz) on ending')
    return p


def _bind(host: str, port: int, allow_non_loopback: bool) -> socket.socket:
    try:
        loopback = ipaddress.ip_address(host).is_loopback
    except ValueError:
        raise ConfigError(f'host = {host!r}: must be an IPv4 address (127.0.0.1)') from None
    if not (loopback or allow_non_loopback):
        raise ConfigError(f'host = {host!r}: must be a loopback address (127.0.0.0/8) '
                          'unless --allow-non-loopback')
    if not 0 <= port <= 65535:
        raise ConfigError(f'port = {port!r}: must be in [0, 65535]')
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except OSError as error:
        sock.close()
        raise ConfigError(f'host:port = {host}:{port}: cannot bind ({error.strerror})') from None
    sock.setblocking(False)
    return sock


def _write_report(path: Path, record) -> None:
    """Written whole or not at all: to a temporary file, then renamed."""
    partial = path.with_name(path.name + '.partial.npz')
    np.savez(partial, **record)
    os.replace(partial, path)


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = _parser().parse_args(argv)
    try:
        options = StageOptions(**{name: getattr(args, name)
                                  for name in STAGE_OPTION_NAMES})
        if args.plant_params is not None:
            config = plant_config_from_file(args.plant_params, options.period_s, args.seed)
        else:
            config = plant_config(PLANT_PARAMETERS.defaults(), options.period_s, args.seed)
        if args.report is not None and not args.report.parent.is_dir():
            raise ConfigError(f'report = {str(args.report)!r}: its directory does not exist')
        sock = _bind(args.host, args.port, args.allow_non_loopback)
    except (ConfigError, OSError) as error:
        print(f'remote_stage: {error}', file=sys.stderr)
        return 2
    server = RemoteStageServer(config, sock, options)
    # The plant's compiled step loaded (compiled on a cache miss) before the clock can
    # start, on a plant of its own: the first steps are not late by it.
    warm = StagePlant(config)
    warm.advance(np.zeros(2))
    _RowWriter(warm)()
    signal.signal(signal.SIGTERM, server.stop)
    signal.signal(signal.SIGINT, server.stop)
    set_timer_slack_ns(1)
    if options.realtime_priority:
        refused = set_realtime_priority(options.realtime_priority)
        print(f'remote_stage: {refused}' if refused else 'remote_stage: the clock runs on '
              f'SCHED_FIFO at priority {options.realtime_priority}', flush=True)
    host, port = sock.getsockname()
    print(f'remote_stage: listening on {host}:{port}', flush=True)
    record = server.run()
    sock.close()
    if args.report is not None:
        _write_report(args.report, record)
    print(f"remote_stage: {record['steps']} steps, {record['commands']} commands applied, "
          f"{record['dropped']} dropped, {record['late']} late, watchdog at step "
          f"{record['watchdog_step']}, stopped at step {record['stop_step']}", flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())

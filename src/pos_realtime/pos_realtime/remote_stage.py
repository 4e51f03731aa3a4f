"""The remote stage: the simulated stage in its own process, on its own clock, over UDP.

Like a DAQ box or an EtherCAT drive, the stage (``remote_stage``,
:class:`RemoteStageServer`) keeps time itself (a period of Ts / ``--pace`` of wall time:
``--pace 0.1`` runs ten times slower than real time, the simulated stage's Ts unchanged),
from the moment its host (the client) says hello, as a DAQ task is started by its host: at
every period boundary t0 + k·Ts it applies the drive it holds (the last command received),
advances the simulated stage one step whether or not a command came, and sends the sample of
step k (its measured tilt) to the client. Woken late by several periods (a loaded machine),
it advances by each of them, holding the drive, and sends the newest sample only. Between
boundaries it blocks on receive with a timeout up to the next boundary (``ppoll``, ns
resolution; no busy polling). The clock runs compiled, without Python per period
(:mod:`pos_realtime.stage_clock`); Python says hello, makes the noise and the record's room
between blocks of periods, and handles the signals. The socket is connected to the client
that said hello: no other sender's datagram reaches the stage. Its link watchdog arms at the
first command: a sample sent and no command come for ``link_timeout_s`` after it (the
stage's own stalls do not count: it sent nothing meanwhile) → the held drive ramps to 0 V at
``ramp_v_per_s`` and stays there (latched: later commands are counted, not applied), as a
drive that lost its master does.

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
import os
import select
import signal
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Optional, Sequence, Tuple

import numpy as np

from pos_common.errors import ConfigError
from pos_plant_sim.kernels import RECORDED_OUTPUTS
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import PlantConfig, StagePlant, plant_config, plant_config_from_file
from pos_realtime import stage_clock
from pos_realtime.clock import set_realtime_priority, set_timer_slack_ns
from pos_realtime.remote_client import RemoteRun, RemoteStageClient, run_remote
from pos_realtime.stage_clock import CLOCK, NEVER, new_record
from pos_realtime.stage_protocol import (COMMAND, DIE_STATUS, HELLO, HELLO_TAG, SAMPLE,
                                         SAMPLE_WORDS, STAGE_OPTION_NAMES, LinkLost,
                                         StageOptions)

__all__ = ['RemoteStageServer', 'RemoteStageClient', 'StageOptions', 'LinkLost', 'run_remote',
           'RemoteRun', 'HELLO', 'COMMAND', 'SAMPLE', 'SAMPLE_WORDS', 'DIE_STATUS', 'main',
           'STAGE_OPTION_NAMES', 'warm_clock']

class RemoteStageServer:
    """The stage's side: ``config``'s simulated stage behind ``sock`` (bound, blocking
    mode off), on its own clock (:class:`StageOptions`), which runs compiled in blocks of
    :attr:`BLOCK_S` of wall time (:mod:`pos_realtime.stage_clock`)."""

    BLOCK_S = 0.1
    """Wall time of one compiled call (1,000 periods at 10 kHz and pace 1; at least one
    period) [s]: how long a signal may wait to be seen (a stop's ramp then begins), so it is
    wall time, not periods: at pace 0.02, 1,000 periods would be 5 s, the orchestrator's
    grace before it kills a process it stopped."""
    RECORD_PIECE = 1 << 16
    """Steps of one piece of the record."""
    NOISE_AHEAD_S = 0.02
    """How often the noise thread draws ahead [s] (:meth:`_draw_ahead`)."""
    DRAWS = 4096
    """Fault draws made at a time (one per command received while commands are dropped)."""

    def __init__(self, config: PlantConfig, sock: socket.socket, options: StageOptions):
        self.plant, self.sock, self.options = StagePlant(config), sock, options
        self.row_width = sum(width for _, width in RECORDED_OUTPUTS) + len(
            self.plant.state.hysteresis)
        self.clock = np.zeros(1, dtype=CLOCK)
        c = self.clock[0]
        c['fd'], c['end_step'] = sock.fileno(), options.steps if options.steps else NEVER
        c['period_ns'] = int(round(options.period_s / options.pace * 1e9))
        c['die_at_step'], c['link_timeout_ns'] = options.die_at_step, options.link_timeout_s * 1e9
        c['ramp_change'] = options.ramp_v_per_s * options.period_s
        c['u_limit'], c['drop_fraction'] = float(config.drive.u_limit_v), options.drop_fraction
        c['delay_ns'] = int(options.delay_ms * 1e6) if options.delay_ms > 0 else 0
        c['delay_at_step'], c['delay_steps'] = options.delay_at_step, options.delay_steps
        c['answered'] = c['watchdog_step'] = c['stop_step'] = -1
        c['unanswered_ns'] = c['pending_from'] = -1
        self._rng = np.random.default_rng(options.fault_seed)
        self._draws = np.zeros(0)
        words = SAMPLE_WORDS + self.row_width
        self._packet = np.zeros(words, dtype=np.int64)
        # The delayed samples' ring: those of the burst and the ones sent while it waits.
        queued = options.delay_steps + int(c['delay_ns'] // c['period_ns']) + 64 \
            if c['delay_ns'] else 1
        self._queue_due = np.zeros(queued, dtype=np.int64)
        self._queue = np.zeros((queued, words), dtype=np.int64)
        self._scratch = np.zeros(8, dtype=np.int64)
        self.block_steps = max(1, int(self.BLOCK_S * 1e9 // int(c['period_ns'])))
        self.pieces = [new_record(self.RECORD_PIECE)]
        self._spare_piece: Optional[stage_clock.StageRecord] = None
        self.client: Optional[Tuple[str, int]] = None
        self._stop = False

    def stop(self, *_):
        """Ramp the drive to 0 V, then end (a signal handler)."""
        self._stop = True
        self.clock[0]['stop'] = True

    def run(self):
        """Run until ``options.steps`` steps are done or :meth:`stop`; return the record
        (a dict of arrays and counters, see the module's docstring)."""
        while self.client is None and not self._stop:      # started by its host's hello
            if select.select([self.sock], [], [], 0.1)[0]:
                self._hello()
        if self.client is not None:
            # Connected: the compiled loop sends with send(), and no other sender's
            # datagram reaches it.
            self.sock.connect(self.client)
        c = self.clock[0]
        ended = threading.Event()
        drawer = threading.Thread(target=self._draw_ahead, args=(ended,), daemon=True,
                                  name='noise ahead')
        drawer.start()
        c['t0_ns'] = time.monotonic_ns() + int(c['period_ns'])
        status = stage_clock.ENDED if self.client is None else stage_clock.RAN
        while status != stage_clock.ENDED:
            self.plant.reserve(self.block_steps + 1)
            status = self._call(stage_clock.stage_run, self.block_steps, self.plant.state,
                                self.clock, self.pieces[-1])
            if status == stage_clock.DIED:
                os._exit(DIE_STATUS)
            if status == stage_clock.NEEDS_ROOM:
                if int(c['pending_from']) - int(c['record_base']) >= self.RECORD_PIECE:
                    piece, self._spare_piece = self._spare_piece, None
                    self.pieces.append(piece or new_record(self.RECORD_PIECE))
                    c['record_base'] += self.RECORD_PIECE
                # a catch-up longer than a block: its noise now
                self.plant.reserve(int(c['pending_newest']) - int(c['pending_from']) + 2)
        ended.set()
        self._call(stage_clock.stage_drain, self.clock)   # those sent count, not applied
        drawer.join()
        return self._result()

    def _draw_ahead(self, ended: threading.Event) -> None:
        """Draw the next blocks' noise and make the record's next piece while the clock
        runs (a thread: the compiled clock runs without the GIL), so that the clock's
        hand-over between blocks finds them made: made there, 4,096 rows of sensor noise
        held the clock 230 µs, a piece of the record 560-670 µs (its pages touched).
        On the normal scheduler, whatever the clock's thread runs on: a thread inherits
        SCHED_FIFO, and drawing beside the clock at its priority held the clock 1.3 ms."""
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))  # 0: this thread
        except OSError:
            pass
        while not ended.wait(self.NOISE_AHEAD_S):
            self.plant.draw_noise_ahead(4 * self.block_steps)
            if self._spare_piece is None:
                self._spare_piece = new_record(self.RECORD_PIECE, touched=True)

    def _call(self, kernel, *head):
        """``kernel`` with the buffers, the fault draws refilled when it asks for them."""
        while True:
            if self.options.drop_fraction and self.clock[0]['draw_at'] >= len(self._draws):
                self._draws = self._rng.random(self.DRAWS)
                self.clock[0]['draw_at'] = 0
            if kernel is stage_clock.stage_run:
                status = kernel(*head, self._draws, self._packet,
                                self._packet.view(np.float64), self._queue_due, self._queue,
                                self._scratch, self._scratch.view(np.float64))
            else:
                status = kernel(*head, self._draws, self._scratch,
                                self._scratch.view(np.float64))
            if status != stage_clock.NEEDS_DRAWS:
                return status

    def _hello(self) -> None:
        while True:
            try:
                packet, address = self.sock.recvfrom(64)
            except BlockingIOError:
                return
            except ConnectionRefusedError:  # an ICMP error of an earlier send
                continue
            if len(packet) == HELLO.size and packet == HELLO_TAG:
                self.client = address

    def _result(self):
        c = self.clock[0]
        rows = int(c['step'])
        result = {name: np.concatenate([getattr(piece, name) for piece in self.pieces])[:rows]
                  for name in self.pieces[0]._fields}
        result.update(steps=rows, commands=int(c['commands']), dropped=int(c['dropped']),
                      late=int(c['late']), watchdog_step=int(c['watchdog_step']),
                      stop_step=int(c['stop_step']), t0_ns=int(c['t0_ns']),
                      period_s=self.options.period_s)
        return result


def warm_clock(config: PlantConfig) -> None:
    """Load the stage's compiled clock (compiled on a cache miss) with calls that run no
    period, on a stage of its own: before the clock starts, so its first steps are not late
    by it (the first call in a process takes 0.1-1 s from the cache)."""
    server = RemoteStageServer(config, socket.socket(socket.AF_INET, socket.SOCK_DGRAM),
                               StageOptions(period_s=config.sample_period_s))
    server.clock[0]['fd'] = -1                      # recv fails at once (EBADF)
    server.sock.close()
    server._call(stage_clock.stage_run, 0, server.plant.state, server.clock,
                 server.pieces[-1])
    server._call(stage_clock.stage_drain, server.clock)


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
    warm_clock(config)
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

"""The loop's side of the remote stage, compiled: the UDP exchange and the law without the GIL.

The remote stage (:mod:`pos_realtime.remote_stage`) keeps its own clock and sends the sample
of each step k at its deadline t0 + k·Ts. A 10 kHz loop cannot exchange those packets from
Python while an executor shares the GIL (CPython switches threads every 5 ms, or at the
switch interval), so the exchange is compiled like the deadline wait
(:mod:`pos_realtime.clock`): ``ppoll``, ``recv`` and ``send`` of glibc called by their symbol
names from numba intrinsics (:mod:`pos_realtime.sockets`), on the socket's descriptor — no
Python per step, nogil, cached on disk. The socket itself is made, bound to 127.0.0.1 and
connected to the stage in Python (:class:`RemoteLink`); the packets are read and written as
8-byte words (the protocol's fields are aligned for that:
:data:`pos_realtime.stage_protocol.SAMPLE`).

Step k (:func:`remote_pid`, :func:`remote_supervised`; the same law and safety step as the
paced kernels of :mod:`pos_realtime.loop`):

1. wait for the stage's sample of step k: blocking in ``ppoll`` (no busy polling), taking
   every packet that has come and keeping the newest; **lateness** = when the step's I/O
   began (the sample taken) minus the step's deadline on the stage's clock;
2. record the stage's row (its outputs and hysteresis state, carried by the sample), run
   the law on r(k+1) and y(k), the safety step, and send the drive answering step k;
   **missed** = that drive was sent after the period ended, or the step's sample never
   came (skipped);
3. a step whose sample never came (the loop fell behind and a newer one is in, or none came
   in time) is **skipped**: its row repeats the step before it (the stage's sample of it was
   not seen), the law steps on the held measurement, and its drive is not sent (it would be
   stale, and a burst of them after a stall of the stage would overflow its socket) — the
   stage holds its last drive meanwhile, as it does.

The link's watchdog, on the loop's side, trips the safety step with ``link_loss``
(:data:`pos_controller.safety.CAUSE_LINK_LOSS`) when: no sample within ``timeout_s`` of a
step's deadline (the stage died, or its link); more than ``max_loss_fraction`` of the
commands sent in a window of ``loss_window_steps`` steps did not reach the stage (the
sample carries the stage's count of commands received and the highest step they answered;
the loop counts the commands it sent for the steps up to each, so those still in flight
are not counted lost); or the stage's own watchdog has tripped (it latched its drive at
0 V). After a link loss the loop goes on on
the stage's clock without it (each step waits at most until its period ends), so the shaped
safe ramp runs at its bounded rate to 0 V and the run ends as any safety stop does.
"""

import ipaddress
import math
import select
import socket
import time
from typing import Optional, Tuple

import numpy as np
from numba import njit

from pos_common.errors import ConfigError
from pos_common.message_constants import HEALTH_OK, SOURCE_PID
from pos_controller import pid, supervisor
from pos_controller.safety import (CAUSE_LINK_LOSS, CAUSE_MISSED_DEADLINES, SafetyState,
                                   default_safety, safety_advance)
from pos_controller.safety import trip as safety_trip_from_outside
from pos_realtime.clock import monotonic_ns
from pos_realtime.sockets import ECONNREFUSED, EINTR, errno, ppoll_in, recv, send
from pos_realtime.parameters import (DEFAULT_LOSS_WINDOW_STEPS, DEFAULT_MAX_LOSS_FRACTION,
                                     DEFAULT_TIMEOUT_S)
from pos_realtime.loop import (TIMING_DONE, PacedRecord, _diagnostics_row, _held_back,
                               _missed_too_long, _record_command, _supervised_source,
                               after_supervised_block, kernel_of, new_timing, record_for)
from pos_simulation.loop_kernels import LOOP_OPTIONS
from pos_realtime.stage_protocol import (HELLO, HELLO_TAG, SAMPLE, SAMPLE_TAG, SAMPLE_WORDS,
                                         LinkLost)

__all__ = ['RemoteLink', 'loopback_address', 'load_kernel', 'remote_pid', 'remote_supervised',
           'remote_kernel_of', 'run_linked', 'LinkedRun', 'LOST_NONE', 'LOST_TIMEOUT',
           'LOST_PACKETS', 'LOST_STAGE_WATCHDOG', 'SENT_RING_STEPS']

# The link's state (int64 slots): the socket, the stage's clock, the watchdog's counters.
(L_FD, L_PERIOD, L_T0, L_TIMEOUT, L_WORDS, L_SENT, L_WINDOW, L_MAX_LOST_PPM,
 L_WINDOW_START, L_WINDOW_LOST, L_WINDOW_SENT, L_LOST, L_LOST_STEP, L_LOST_VALUE, L_LOST_SENT,
 L_SKIPPED) = range(16)
LINK_SLOTS = 16
LOST_NONE, LOST_TIMEOUT, LOST_PACKETS, LOST_STAGE_WATCHDOG = 0, 1, 2, 3
"""Why the link was lost (slot L_LOST)."""
# Words of a sample (stage_protocol.SAMPLE, 8 bytes each) and of a command (COMMAND).
_W_MAGIC, _W_STEP, _W_DEADLINE, _W_MEASURED, _W_TRUTH = 0, 1, 2, 3, 5
_W_RECEIVED, _W_ANSWERED, _W_WATCHDOG = 9, 12, 13
_SAMPLE_MAGIC = int.from_bytes(b'PSMP\0\0\0\0', 'little')
_COMMAND_MAGIC = int.from_bytes(b'PCMD\0\0\0\0', 'little')
_COMMAND_BYTES = 32
SENT_RING_STEPS = 1 << 20
"""Steps of the commands-sent count kept (105 s at 10 kHz; 8 MiB instead of 8 bytes a
step: 288 MB an hour): the loss count reads it at the highest step the stage has answered,
which is that far behind only if the stage answered nothing for so long (its own watchdog
ramps after ``link_timeout_s`` without a command); then it counts from the oldest step
kept, which makes more commands lost, never fewer."""
_NEWEST, _HELD, _SCRATCH = 0, 1, 2
"""Rows of the link's words: the newest sample received, the one the last step used, the
receive buffer."""
@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _drain(link, words):
    """Every packet that has come: the newest sample (a step after the newest so far) into
    the NEWEST row; anything else is dropped."""
    fd, size = link[L_FD], link[L_WORDS]
    scratch = words[_SCRATCH]
    while True:
        n = recv(fd, scratch, scratch.shape[0] * 8)
        if n < 0:
            error = errno()
            if error == EINTR or error == ECONNREFUSED:     # an earlier send's ICMP error
                continue
            return
        if (n == size * 8 and scratch[_W_MAGIC] == _SAMPLE_MAGIC
                and scratch[_W_STEP] > words[_NEWEST, _W_STEP]):
            for i in range(size):
                words[_NEWEST, i] = scratch[i]


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _lose(link, cause, step, value):
    if link[L_LOST] == LOST_NONE:
        link[L_LOST], link[L_LOST_STEP], link[L_LOST_VALUE] = cause, step, value


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _remote_begin(k, link, words, floats, sent_cum, lateness, truth, measured, record):
    """Wait for step k's sample; stamp its lateness; its row (or the held one) into the
    record, truth and measured; the link's watchdog. Whether the sample was step k's."""
    period = link[L_PERIOD]
    deadline = link[L_T0] + k * period
    wait_end = deadline + (link[L_TIMEOUT] if link[L_LOST] == LOST_NONE else period)
    while True:
        _drain(link, words)
        if words[_NEWEST, _W_STEP] >= k:
            break
        now = monotonic_ns()
        if now >= wait_end:
            _lose(link, LOST_TIMEOUT, k, now - deadline)
            break
        ppoll_in(link[L_FD], wait_end - now)
    lateness[k] = monotonic_ns() - deadline
    fresh = words[_NEWEST, _W_STEP] == k
    size = link[L_WORDS]
    if fresh:
        for i in range(size):
            words[_HELD, i] = words[_NEWEST, i]
        if words[_HELD, _W_WATCHDOG] >= 0:
            _lose(link, LOST_STAGE_WATCHDOG, k, words[_HELD, _W_WATCHDOG])
    else:
        link[L_SKIPPED] += 1
    if k - link[L_WINDOW_START] >= link[L_WINDOW]:
        # The commands sent for the steps up to the highest one the stage was answered, less
        # those it received, are lost (those still in flight answer later steps).
        # The ring keeps steps k - ring ... k - 1: a stage silent for longer than that is
        # counted from the oldest kept (more lost, never fewer).
        highest = max(words[_NEWEST, _W_ANSWERED], k - sent_cum.shape[0])
        sent_so_far = sent_cum[highest % sent_cum.shape[0]] if highest >= 0 else 0
        lost_so_far = sent_so_far - words[_NEWEST, _W_RECEIVED]
        lost, sent = lost_so_far - link[L_WINDOW_LOST], sent_so_far - link[L_WINDOW_SENT]
        if lost * 1_000_000 > link[L_MAX_LOST_PPM] * sent:
            if link[L_LOST] == LOST_NONE:
                link[L_LOST_SENT] = sent
            _lose(link, LOST_PACKETS, k, lost)
        link[L_WINDOW_START], link[L_WINDOW_LOST], link[L_WINDOW_SENT] = (k, lost_so_far,
                                                                          sent_so_far)
    held = floats[_HELD]
    row = record.plant[k % record.plant.shape[0]]
    for i in range(row.shape[0]):
        row[i] = held[SAMPLE_WORDS + i]
    truth[k, 0], truth[k, 1] = held[_W_TRUTH], held[_W_TRUTH + 1]
    measured[k, 0], measured[k, 1] = held[_W_MEASURED], held[_W_MEASURED + 1]
    return fresh


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _remote_drive(k, link, command, fcommand, sent_cum, measured, u, safety, u_out, lateness,
                  io_latency, missed, fresh):
    """The law's drive through the safety step, sent to the stage as the answer to step k
    if its sample came (a skipped step's answer would be stale, and a burst of them after a
    stall of the stage would overflow its socket) or the link is lost (the ramp goes out
    to a stage that may still listen); the I/O latency [ns], from the sample received to the
    drive sent (or, skipped, to the step's work done); missed if sent after the period ended
    or skipped. Whether the safe ramp is done."""
    _, done, u_x, u_y = safety_advance(measured[k, 0], measured[k, 1], u[0], u[1], safety)
    u_out[k, 0], u_out[k, 1] = u_x, u_y
    sent = fresh or link[L_LOST] != LOST_NONE
    if sent:
        command[0], command[1] = _COMMAND_MAGIC, k
        fcommand[2], fcommand[3] = u_x, u_y
        send(link[L_FD], command, _COMMAND_BYTES)   # a stage gone: its watchdog says so
        link[L_SENT] += 1
    ring = sent_cum.shape[0]
    sent_cum[k % ring] = (sent_cum[(k - 1) % ring] if k > 0 else 0) + (1 if sent else 0)
    deadline = link[L_T0] + k * link[L_PERIOD]
    now = monotonic_ns()
    io_latency[k] = now - deadline - lateness[k]
    missed[k] = not fresh or now > deadline + link[L_PERIOD]
    return done


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _link_trip(k, link, safety, was_lost):
    """Trip ``link_loss`` once the link is lost; whether it was lost at this step (the
    kernel returns after it, so that the caller says why)."""
    if link[L_LOST] != LOST_NONE:
        safety_trip_from_outside(safety, CAUSE_LINK_LOSS, k)
        return not was_lost
    return False


@njit(cache=True, nogil=True, error_model='numpy')
def remote_pid(start, stop, link, words, floats, command, fcommand, sent_cum, reference,
               law_state, truth, measured, u_out, lateness, io_latency, missed, safety, record,
               timing):
    """Steps ``start`` … ``stop`` − 1 of the PID on the remote stage (module docstring);
    truth, measured, u_out (steps, 2), lateness and io_latency [ns], missed as
    :func:`~pos_realtime.loop.paced_pid`'s; ``timing`` the slots shared with the executor
    (:func:`pos_realtime.loop.new_timing`; its clock slots unused: the link's are the
    stage's). Returns ``stop``, the next step's index after the step at which the link was
    lost or the safe ramp was done, or the step held back
    (:func:`pos_realtime.loop._held_back`)."""
    return _remote_pid_loop(start, stop, link, words, floats, command, fcommand, sent_cum,
                            reference, law_state, truth, measured, u_out, lateness, io_latency,
                            missed, safety, record, timing, np.empty(2),
                            np.zeros(2, dtype=np.bool_), np.empty(6))


@njit(**LOOP_OPTIONS)
def _remote_pid_loop(start, stop, link, words, floats, command, fcommand, sent_cum, reference,
                     law_state, truth, measured, u_out, lateness, io_latency, missed, safety,
                     record, timing, u, saturated, terms):
    was_lost = link[L_LOST] != LOST_NONE
    for k in range(start, stop):
        if k > start and _held_back(k, timing):
            return k
        fresh = _remote_begin(k, link, words, floats, sent_cum, lateness, truth, measured,
                              record)
        lost_now = _link_trip(k, link, safety, was_lost)
        pid.law_step(reference[k + 1], measured[k], law_state, u, saturated, terms)
        done = _remote_drive(k, link, command, fcommand, sent_cum, measured, u, safety, u_out,
                             lateness, io_latency, missed, fresh)
        if _missed_too_long(k, timing, missed):
            safety_trip_from_outside(safety, CAUSE_MISSED_DEADLINES, k + 1)
        _record_command(k, u_out, saturated, SOURCE_PID, record)
        _diagnostics_row(k, HEALTH_OK, reference, measured, terms, record)
        timing[TIMING_DONE] = k + 1
        if done or lost_now:
            return k + 1
    return stop


@njit(cache=True, nogil=True, error_model='numpy')
def remote_supervised(start, stop, link, words, floats, command, fcommand, sent_cum,
                      reference, law_state, truth, measured, u_out, lateness, io_latency,
                      missed, safety, record, timing):
    """Steps ``start`` … ``stop`` − 1 of MVSTC under its guard on the remote stage; returns
    early as :func:`~pos_realtime.loop.paced_supervised` does, and after the step at which
    the link was lost."""
    return _remote_supervised_loop(start, stop, link, words, floats, command, fcommand,
                                   sent_cum, reference, law_state, truth, measured, u_out,
                                   lateness, io_latency, missed, safety, record, timing,
                                   np.empty(2), np.zeros(2, dtype=np.bool_), np.empty(10))


@njit(**LOOP_OPTIONS)
def _remote_supervised_loop(start, stop, link, words, floats, command, fcommand, sent_cum,
                            reference, law_state, truth, measured, u_out, lateness, io_latency,
                            missed, safety, record, timing, u, saturated, terms):
    counts = law_state.counts[0]
    was_lost = link[L_LOST] != LOST_NONE
    for k in range(start, stop):
        if k > start and _held_back(k, timing):
            return k
        fresh = _remote_begin(k, link, words, floats, sent_cum, lateness, truth, measured,
                              record)
        lost_now = _link_trip(k, link, safety, was_lost)
        supervisor.law_step(reference[k + 1], measured[k], law_state, u, saturated, terms)
        done = _remote_drive(k, link, command, fcommand, sent_cum, measured, u, safety, u_out,
                             lateness, io_latency, missed, fresh)
        if _missed_too_long(k, timing, missed):
            safety_trip_from_outside(safety, CAUSE_MISSED_DEADLINES, k + 1)
        _record_command(k, u_out, saturated, _supervised_source(counts), record)
        estimates = _diagnostics_row(k, counts.health, reference, measured, terms, record)
        if estimates.shape[0] > 0:
            supervisor.fill_estimates(law_state.theta, law_state.covariance,
                                      law_state.prediction_error, estimates)
        if counts.trip_reason != 0 or counts.switched:
            return k + 1        # DONE after the caller records the step's source again
        timing[TIMING_DONE] = k + 1
        if done or lost_now:
            return k + 1
    return stop


def remote_kernel_of(law):
    """(the remote kernel, whether it is the supervised one) of ``law`` (as
    :func:`pos_realtime.loop.kernel_of`)."""
    _, supervised = kernel_of(law)
    return (remote_supervised if supervised else remote_pid), supervised


def loopback_address(host: str, port: int) -> Tuple[str, int]:
    """(host, port) of a remote stage, checked: a loopback IPv4 address, a port in
    1-65535.

    Raises
    ------
    ConfigError
        Either is not (one line naming it).
    """
    try:
        loopback = ipaddress.IPv4Address(host).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        raise ConfigError(f"parameter 'remote.host' = {host!r}: must be a loopback IPv4 "
                          'address (127.0.0.1)')
    if isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 65536:
        raise ConfigError(f"parameter 'remote.port' = {port!r}: must be in [1, 65535] (the "
                          'orchestrator sets it to the port of the stage it starts)')
    return host, port


def load_kernel(law, plant_state) -> None:
    """Load ``law``'s remote kernel (compiled on a cache miss) with a zero-step call on
    arrays of the types a run passes (``plant_state``: the stage's plant, for the record's
    width): the first call in a process takes 0.1-1 s from the cache, and must not land
    after the stage's clock has started."""
    kernel, _ = remote_kernel_of(law)
    words = np.zeros((3, 2), dtype=np.int64)
    command = np.zeros(4, dtype=np.int64)
    empty = np.zeros((0, 2))
    kernel(0, 0, np.zeros(LINK_SLOTS, dtype=np.int64), words, words.view(np.float64),
           command, command.view(np.float64), np.zeros(0, dtype=np.int64), np.zeros((1, 2)),
           law.state, empty, empty,
           np.zeros((0, 2)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
           np.zeros(0, dtype=np.bool_),
           default_safety(law, 1e-4, enabled=False), record_for(law, plant_state, 1, 1),
           new_timing())


class RemoteLink:
    """The loop's end of the link to the remote stage at ``address`` (host, port; loopback
    only): a UDP socket bound to 127.0.0.1, connected to the stage, and the compiled
    kernels' state (module docstring). ``row_width`` is the recorded row the loop expects
    (19 + the hysteresis state; the stage must run the same plant). Units in the names.

    Raises
    ------
    ConfigError
        A host that is not a loopback IPv4 address, a port outside 1-65535, or a bad
        watchdog setting (one line naming it).
    """

    def __init__(self, address: Tuple[str, int], sample_period_s: float, row_width: int,
                 timeout_s: float = DEFAULT_TIMEOUT_S,
                 max_loss_fraction: float = DEFAULT_MAX_LOSS_FRACTION,
                 loss_window_steps: int = DEFAULT_LOSS_WINDOW_STEPS):
        host, port = loopback_address(*address)
        if not 0 < timeout_s < math.inf or not 0 <= max_loss_fraction <= 1 or \
                loss_window_steps < 1:
            raise ConfigError(f'remote link: timeout_s = {timeout_s!r}, max_loss_fraction = '
                              f'{max_loss_fraction!r}, loss_window_steps = '
                              f'{loss_window_steps!r}: must be > 0 s, in [0, 1], ≥ 1')
        self.address, self.sample_period_s = (host, port), sample_period_s
        self.timeout_s = timeout_s
        self.words_per_sample = SAMPLE_WORDS + row_width
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.sock.connect(self.address)
        self.sock.setblocking(False)
        self.words = np.zeros((3, self.words_per_sample + 1), dtype=np.int64)
        self.words[_NEWEST, _W_STEP] = -1
        self.floats = self.words.view(np.float64)
        self.command = np.zeros(4, dtype=np.int64)
        self.fcommand = self.command.view(np.float64)
        self.sent_cum = np.zeros(SENT_RING_STEPS, dtype=np.int64)
        """Commands sent for the steps up to each (the loss count's), step k in row
        k % SENT_RING_STEPS."""
        link = self.link = np.zeros(LINK_SLOTS, dtype=np.int64)
        link[L_FD] = self.sock.fileno()
        link[L_PERIOD] = int(round(sample_period_s * 1e9))
        link[L_TIMEOUT] = int(round(timeout_s * 1e9))
        link[L_WORDS] = self.words_per_sample
        link[L_WINDOW] = loss_window_steps
        link[L_MAX_LOST_PPM] = int(round(max_loss_fraction * 1e6))
        self.max_loss_fraction = max_loss_fraction

    def start(self, timeout_s: float) -> int:
        """Say hello (the stage's clock starts) and wait up to ``timeout_s`` for its first
        sample; the stage's t0 [ns, CLOCK_MONOTONIC].

        Raises
        ------
        LinkLost
            No sample within ``timeout_s``.
        ConfigError
            The stage's samples carry rows of another width (another plant).
        """
        self.sock.send(HELLO.pack(HELLO_TAG))
        end = time.monotonic() + timeout_s
        while True:
            left = end - time.monotonic()
            if left <= 0:
                raise LinkLost(f'remote stage at {self.address[0]}:{self.address[1]}: no '
                               f'sample within {timeout_s:g} s of the hello')
            select.select([self.sock], [], [], left)
            try:
                packet = self.sock.recv(65536)
            except (BlockingIOError, ConnectionRefusedError):
                continue
            if len(packet) < SAMPLE.size or packet[:4] != SAMPLE_TAG:
                continue
            if len(packet) != self.words_per_sample * 8:
                raise ConfigError(
                    f'remote stage at {self.address[0]}:{self.address[1]}: its samples carry '
                    f'rows of {len(packet) // 8 - SAMPLE_WORDS} values, this loop records '
                    f'{self.words_per_sample - SAMPLE_WORDS} (is its plant the same?)')
            break
        words = np.frombuffer(packet, dtype=np.int64)
        self.words[_NEWEST, :len(words)] = words
        self.words[_HELD, :len(words)] = words
        self.link[L_T0] = words[_W_DEADLINE] - words[_W_STEP] * self.link[L_PERIOD]
        return int(self.link[L_T0])

    @property
    def lost(self) -> int:
        """Why the link was lost (LOST_*; LOST_NONE: it was not)."""
        return int(self.link[L_LOST])

    @property
    def skipped(self) -> int:
        """Steps whose sample never came in time."""
        return int(self.link[L_SKIPPED])

    def lost_text(self) -> Optional[str]:
        """One line on why the link was lost, or None."""
        cause, step, value = (int(self.link[i]) for i in (L_LOST, L_LOST_STEP, L_LOST_VALUE))
        where = f'remote stage at {self.address[0]}:{self.address[1]}'
        if cause == LOST_TIMEOUT:
            return (f'{where}: no sample for step {step} within {self.timeout_s:g} s of its '
                    'deadline (link_loss)')
        if cause == LOST_PACKETS:
            sent, window = int(self.link[L_LOST_SENT]), int(self.link[L_WINDOW])
            return (f'{where}: {value} of the {sent} commands of the last {window} steps did '
                    f'not reach the stage (allowed {self.max_loss_fraction:.2%}) at step {step} '
                    '(link_loss)')
        if cause == LOST_STAGE_WATCHDOG:
            return (f"{where}: the stage's own link watchdog tripped at its step {value} "
                    f'(seen at step {step}; link_loss)')
        return None

    def close(self) -> None:
        self.sock.close()


class LinkedRun:
    """A ROS-free run over the link (:func:`run_linked`): truth, measured [rad], u [V]
    (steps, 2), lateness and I/O latency [ns], missed (steps,), the steps skipped and the
    link's loss (its line, or None)."""

    def __init__(self, truth, measured, u, lateness_ns, io_latency_ns, missed, skipped,
                 lost_text):
        self.truth, self.measured, self.u = truth, measured, u
        self.lateness_ns, self.io_latency_ns, self.missed = lateness_ns, io_latency_ns, missed
        self.skipped, self.lost_text = skipped, lost_text


def run_linked(link: RemoteLink, law, reference: np.ndarray, steps: int,
               block_steps: int = 1000, safety: Optional[SafetyState] = None,
               record: Optional[PacedRecord] = None, start_timeout_s: float = 10.0,
               row_width_plant=None) -> LinkedRun:
    """``law`` on the remote stage over ``link`` for ``steps`` steps of the stage's clock
    (reference (steps + 1, 2) [rad]), in compiled blocks; ``safety`` stepped after the law
    (by default with its checks off: a link loss still trips it); after a trip the run
    ends at the step its ramp reached 0 V. ``record`` (:func:`~pos_realtime.loop.
    record_for`) receives what the loop node records; by default a one-row ring sized from
    ``row_width_plant`` (a plant state of the stage's plant).

    Raises
    ------
    LinkLost
        No first sample within ``start_timeout_s``.
    """
    kernel, supervised = remote_kernel_of(law)
    if safety is None:
        safety = default_safety(law, link.sample_period_s, enabled=False)
    if record is None:
        record = record_for(law, row_width_plant, 1, 2 ** 62)
    reference = np.ascontiguousarray(reference, dtype=float)
    truth, measured, u = (np.empty((steps, 2)) for _ in range(3))
    lateness = np.zeros(steps, dtype=np.int64)
    io_latency = np.zeros(steps, dtype=np.int64)
    missed = np.zeros(steps, dtype=np.bool_)
    args = (link.link, link.words, link.floats, link.command, link.fcommand, link.sent_cum,
            reference)
    timing = new_timing()
    kernel(0, 0, *args, law.state, truth, measured, u, lateness, io_latency, missed, safety,
           record, timing)
    link.start(start_timeout_s)
    done = 0
    status = safety.status[0]
    while done < steps and not status['done']:
        done = kernel(done, min(done + block_steps, steps), *args, law.state, truth, measured,
                      u, lateness, io_latency, missed, safety, record, timing)
        if supervised:
            after_supervised_block(law, done, record)
    return LinkedRun(truth[:done], measured[:done], u[:done], lateness[:done],
                     io_latency[:done], missed[:done], link.skipped, link.lost_text())

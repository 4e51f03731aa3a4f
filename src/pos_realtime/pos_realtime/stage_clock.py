"""The remote stage's clock, compiled: its periods, its socket and its watchdog without Python.

A DAQ box or an EtherCAT drive keeps its own time in hardware; the simulated one
(:mod:`pos_realtime.remote_stage`) keeps it here, in one compiled loop per block of periods
(:func:`stage_run`, nogil, cached on disk): at each period boundary t0 + k·P it applies the
drive it holds, advances the simulated stage (:func:`pos_plant_sim.kernels.plant_advance`)
and sends the sample of step k; between boundaries it blocks in ``ppoll`` on its socket
(:mod:`pos_realtime.sockets`; no busy polling) and takes the commands that come. Written in
Python, the same period cost the stage 40-60 µs of CPU (select, recvfrom, the plant's call,
struct packing, the record) and left it late by hundreds of µs on a loaded 2-core machine;
here a period costs its system calls and the plant's step.

Python does what needs Python, between blocks (each at most ``max_steps`` periods, so a
signal is seen within a block's time): the hello (the client's address; the socket is then
connected to it, so datagrams of any other sender are not even received), the noise rows of
the plant (:meth:`pos_plant_sim.plant.StagePlant.reserve`), the record's room, the fault
draws (uniform, from the seeded generator: one per command received when commands are
dropped), a stop asked by a signal (``stop``), and ``--die-at-step`` (``os._exit``). The
kernel returns :data:`RAN` (a block done), :data:`NEEDS_ROOM` (noise or record exhausted
before the step ``pending_from``), :data:`NEEDS_DRAWS`, :data:`DIED` (the step ``die_at_step``
is next) or :data:`ENDED` (``end_step`` reached, or stopped with the drive at 0 V); it
resumes where it returned.

The state (:data:`CLOCK`, one record, read by name) and the step's semantics are the
module docstring's of :mod:`pos_realtime.remote_stage`: woken late by several periods, the
stage advances by each of them holding its drive and sends the newest sample only; its link
watchdog measures how long a sample sent has waited for an answer (its own stalls do not
count); tripped or stopping, the held drive ramps to 0 V by ``ramp_change`` a period.
"""

import math
from typing import NamedTuple

import numpy as np

from pos_plant_sim.kernels import noise_rows_left, plant_advance, record_row
from pos_realtime.clock import monotonic_ns
from pos_realtime.sockets import ECONNREFUSED, EINTR, errno, ppoll_in, recv, send
from pos_realtime.stage_protocol import COMMAND, COMMAND_TAG, SAMPLE_TAG, SAMPLE_WORDS
from pos_simulation.loop_kernels import LOOP_OPTIONS
from numba import njit

__all__ = ['CLOCK', 'StageRecord', 'new_record', 'stage_run', 'stage_drain', 'RAN',
           'NEEDS_ROOM', 'NEEDS_DRAWS', 'DIED', 'ENDED', 'NEVER']

RAN, NEEDS_ROOM, NEEDS_DRAWS, DIED, ENDED = 0, 1, 2, 3, 4
"""What :func:`stage_run` returned for (module docstring)."""
NEVER = 1 << 62
"""``end_step`` of a stage that runs until it is stopped."""

CLOCK = np.dtype([
    ('fd', 'i8'), ('period_ns', 'i8'), ('t0_ns', 'i8'), ('step', 'i8'), ('end_step', 'i8'),
    ('die_at_step', 'i8'),
    ('link_timeout_ns', 'f8'), ('ramp_change', 'f8'), ('u_limit', 'f8'), ('drive', 'f8', (2,)),
    ('drop_fraction', 'f8'), ('draw_at', 'i8'),
    ('delay_ns', 'i8'), ('delay_at_step', 'i8'), ('delay_steps', 'i8'),
    ('queue_head', 'i8'), ('queue_count', 'i8'),
    ('commands', 'i8'), ('dropped', 'i8'), ('late', 'i8'), ('answered', 'i8'),
    ('watchdog_step', 'i8'), ('stop_step', 'i8'), ('armed', 'b1'), ('unanswered_ns', 'i8'),
    ('stop', 'b1'),
    ('pending_from', 'i8'), ('pending_newest', 'i8'), ('pending_woke', 'i8'),
    ('record_base', 'i8')], align=True)
"""The stage's clock, settings and counters (one record; ns, V, V a period):
``step`` the next period to begin; ``end_step`` :data:`NEVER` or ``--steps``;
``link_timeout_ns`` (float, compared as the seconds × 1e9 it was given);
``ramp_change`` the watchdog's and the stop's change of the drive a period [V];
``drive`` the drive held [V]; ``draw_at`` the next fault draw; the delayed samples' queue
(head, count); the counters of :mod:`pos_realtime.remote_stage`'s report; ``armed`` a
command has come; ``unanswered_ns`` when the oldest sample not yet answered was sent (−1:
none); ``stop`` asked to stop (ramp to 0 V, then end); ``pending_*`` the periods begun but
not all advanced (from, newest, the time the stage woke; ``pending_from`` −1: none);
``record_base`` the step of the record's row 0 (the record is kept in pieces)."""

_SAMPLE_MAGIC = int.from_bytes(SAMPLE_TAG + b'\0\0\0\0', 'little')
_COMMAND_MAGIC = int.from_bytes(COMMAND_TAG + b'\0\0\0\0', 'little')
_COMMAND_BYTES = COMMAND.size
# Words of a sample (stage_protocol.SAMPLE): int64 words, the floats read through a view.
_W_STEP, _W_DEADLINE, _W_MEASURED, _W_TRUTH, _W_DRIVE, _W_COMMANDS = 1, 2, 3, 5, 7, 9


class StageRecord(NamedTuple):
    """A piece of the stage's per-step record (row i is step ``record_base`` + i; Python
    starts a new piece when one is full: growing one by copying stalled the clock for 7-16
    ms at 65,536 and 131,072 rows):
    the drive held over the period before step k (applied to reach it) [V], the true and
    measured tilt [rad], the stage's wake-up lateness [ns], the commands applied so far."""

    drive_v: np.ndarray
    truth_rad: np.ndarray
    measured_rad: np.ndarray
    lateness_ns: np.ndarray
    commands_so_far: np.ndarray


def new_record(rows: int, touched: bool = False) -> StageRecord:
    """A piece of record with room for ``rows`` steps; ``touched``: its pages written now
    (not at the clock's first write to each)."""
    make = np.ones if touched else np.zeros
    piece = StageRecord(make((rows, 2)), make((rows, 2)), make((rows, 2)),
                        make(rows, dtype=np.int64), make(rows, dtype=np.int64))
    if touched:
        for array in piece:
            array.fill(0)
    return piece


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _transmit(c, packet, nbytes):
    if c.unanswered_ns < 0:
        c.unanswered_ns = monotonic_ns()
    send(c.fd, packet, nbytes)      # a client gone (ICMP unreachable): keep time


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _command(c, answers, u_x, u_y, step, draws):
    if c.drop_fraction > 0.0:
        draw = draws[c.draw_at]
        c.draw_at += 1
        if draw < c.drop_fraction:
            c.dropped += 1
            return
    c.commands += 1
    c.answered = max(c.answered, answers)
    c.armed, c.unanswered_ns = True, -1
    if answers < step - 1:          # the answer to a step before the one ending now
        c.late += 1
    if c.watchdog_step >= 0 or c.stop or not (math.isfinite(u_x) and math.isfinite(u_y)):
        return      # latched at 0 V (or stopping); a non-finite command is not applied
    c.drive[0] = min(max(u_x, -c.u_limit), c.u_limit)
    c.drive[1] = min(max(u_y, -c.u_limit), c.u_limit)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _take_commands(c, step, draws, scratch, fscratch):
    """Every packet that has come (commands applied; anything else dropped); NEEDS_DRAWS
    before a packet is taken that may need a fault draw none is left for, else RAN."""
    while True:
        if c.drop_fraction > 0.0 and c.draw_at >= draws.shape[0]:
            return NEEDS_DRAWS
        n = recv(c.fd, scratch, scratch.shape[0] * 8)
        if n < 0:
            error = errno()
            if error == EINTR or error == ECONNREFUSED:     # an earlier send's ICMP error
                continue
            return RAN
        if n == _COMMAND_BYTES and scratch[0] == _COMMAND_MAGIC:
            _command(c, scratch[1], fscratch[2], fscratch[3], step, draws)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _receive_until(c, deadline, step, draws, queue_due, queue, scratch, fscratch):
    """Take commands until ``deadline`` [ns], blocking in ppoll, and send the delayed
    samples when they are due. What has arrived is taken even when the stage is late (a
    stage behind its clock would otherwise leave it queued until the socket overflows)."""
    size = queue.shape[0]
    while True:
        status = _take_commands(c, step, draws, scratch, fscratch)
        if status != RAN:
            return status
        now = monotonic_ns()
        while c.queue_count > 0 and queue_due[c.queue_head] <= now:
            _transmit(c, queue[c.queue_head], queue.shape[1] * 8)
            c.queue_head = (c.queue_head + 1) % size
            c.queue_count -= 1
        if now >= deadline:
            return RAN
        wake = min(deadline, queue_due[c.queue_head]) if c.queue_count > 0 else deadline
        ppoll_in(c.fd, max(wake - now, 0))


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _watchdog(c, step):
    # The time a sample has waited for an answer, not the time since the last command: a
    # stage that was itself preempted for longer than the timeout sent nothing that could
    # be answered meanwhile, and must not trip for its own stall. Measured at the step's
    # deadline, not at the wake-up that advances it: woken late, the stage advances by each
    # period it missed, and the watchdog trips at the step a stage keeping time would have
    # tripped at (at the wake-up, a stall of 9 ms made it trip 41 periods after the last
    # command with a timeout of 50).
    if (c.watchdog_step < 0 and c.armed and c.unanswered_ns >= 0
            and c.t0_ns + step * c.period_ns - c.unanswered_ns > c.link_timeout_ns):
        c.watchdog_step = step
    if c.stop and c.stop_step < 0:
        c.stop_step = step
    if c.watchdog_step >= 0 or c.stop_step >= 0:
        change = c.ramp_change
        for axis in range(2):
            c.drive[axis] = c.drive[axis] - min(max(c.drive[axis], -change), change)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _send_sample(c, plant, step, packet, fpacket, queue_due, queue):
    o = plant.out[0]
    packet[0], packet[_W_STEP] = _SAMPLE_MAGIC, step
    packet[_W_DEADLINE] = c.t0_ns + step * c.period_ns
    for axis in range(2):
        fpacket[_W_MEASURED + axis] = o.measured[axis]
        fpacket[_W_TRUTH + axis] = o.theta[axis]
        fpacket[_W_DRIVE + axis] = c.drive[axis]
    packet[_W_COMMANDS], packet[_W_COMMANDS + 1] = c.commands, c.dropped
    packet[_W_COMMANDS + 2], packet[_W_COMMANDS + 3] = c.late, c.answered
    packet[_W_COMMANDS + 4] = c.watchdog_step
    record_row(plant, fpacket[SAMPLE_WORDS:])
    size = queue.shape[0]
    delayed = c.delay_ns > 0 and c.delay_at_step <= step < c.delay_at_step + c.delay_steps
    if not delayed and c.queue_count == 0:
        _transmit(c, packet, packet.shape[0] * 8)
        return
    if c.queue_count == size:       # full (the queue is sized for the delay): oldest out
        _transmit(c, queue[c.queue_head], queue.shape[1] * 8)
        c.queue_head = (c.queue_head + 1) % size
        c.queue_count -= 1
    last = (c.queue_head + c.queue_count - 1) % size
    # Delayed by delay_ns, or queued behind the delayed ones (their order kept).
    due = monotonic_ns() + c.delay_ns if delayed else queue_due[last]
    at = (c.queue_head + c.queue_count) % size
    queue_due[at] = due
    for i in range(packet.shape[0]):
        queue[at, i] = packet[i]
    c.queue_count += 1


@njit(**LOOP_OPTIONS)
def stage_run(max_steps, plant, clock, record, draws, packet, fpacket, queue_due, queue,
              scratch, fscratch):
    """Run the stage's clock for at most ``max_steps`` periods (module docstring).

    ``plant`` a :class:`pos_plant_sim.kernels.PlantState` (noise reserved); ``clock`` a (1,)
    :data:`CLOCK`; ``record`` the :class:`StageRecord` piece from ``record_base`` on;
    ``draws`` the fault draws (uniform [0, 1), read from ``clock.draw_at``); ``packet`` /
    ``fpacket`` a sample's int64 words and their float64 view (SAMPLE_WORDS + the recorded
    row); ``queue_due`` (Q,) [ns] and ``queue`` (Q, words) the delayed samples' ring;
    ``scratch`` / ``fscratch`` the receive buffer (8 words) and its view. Returns RAN,
    NEEDS_ROOM, NEEDS_DRAWS, DIED or ENDED."""
    c = clock[0]
    capacity = record.lateness_ns.shape[0]
    ran = 0
    while True:
        if c.pending_from < 0:
            if c.step >= c.end_step or (c.stop and c.drive[0] == 0.0 and c.drive[1] == 0.0):
                return ENDED
            if ran >= max_steps:
                return RAN
            k = c.step
            status = _receive_until(c, c.t0_ns + k * c.period_ns, k, draws, queue_due, queue,
                                    scratch, fscratch)
            if status != RAN:
                return status
            woke = monotonic_ns()
            # Every step whose deadline has passed is advanced now (a stage late by several
            # periods still moves by each of them, holding its drive); only the newest
            # sample goes out, as a DAQ's newest reading overwrites those not read.
            newest = max(k, (woke - c.t0_ns) // c.period_ns)
            c.pending_from, c.pending_newest = k, min(newest, c.end_step - 1)
            c.pending_woke = woke
        woke = c.pending_woke
        while c.pending_from <= c.pending_newest:
            j = c.pending_from
            row = j - c.record_base
            if row >= capacity or (j > 0 and noise_rows_left(plant) < 1):
                return NEEDS_ROOM
            if j == c.die_at_step:
                return DIED
            if j > 0:
                _watchdog(c, j)
                plant_advance(c.drive[0], c.drive[1], plant)
            o = plant.out[0]
            for axis in range(2):
                record.drive_v[row, axis] = c.drive[axis]
                record.truth_rad[row, axis] = o.theta[axis]
                record.measured_rad[row, axis] = o.measured[axis]
            record.lateness_ns[row] = woke - (c.t0_ns + j * c.period_ns)
            record.commands_so_far[row] = c.commands
            c.pending_from = j + 1
            ran += 1
        newest = c.pending_newest
        _send_sample(c, plant, newest, packet, fpacket, queue_due, queue)
        c.step, c.pending_from = newest + 1, -1


@njit(**LOOP_OPTIONS)
def stage_drain(clock, draws, scratch, fscratch):
    """Take the commands already come (on ending: they count, though not applied);
    NEEDS_DRAWS if a fault draw ran out, else RAN."""
    c = clock[0]
    return _take_commands(c, c.step, draws, scratch, fscratch)

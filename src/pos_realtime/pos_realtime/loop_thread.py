"""The loop node's loop thread: compiled blocks between which it takes the run's changes (ROS-free).

:class:`LoopThread` is the half of :class:`pos_realtime.loop_node.LoopNode` that runs in its
own thread (the executor's half, in the main thread, puts the node on ROS): blocks of the
paced kernel (:mod:`pos_realtime.loop`, or the remote stage's,
:mod:`pos_realtime.remote_link`) of ``block_steps`` steps without the GIL, and between
them, at a step boundary, the live changes and the schedule's entries, a reference that ran
dry (the setpoint held, then the reference watchdog), the missed-deadline watchdog, the
law's events, and its progress handed over under the node's lock. What the two halves
share is the node's: the run's arrays and records, ``_lock``, ``_wake``, ``_stop``, the
reference's ``_available`` rows, the executor's published rows, the queue of accepted
changes and the loop's events.
"""

import os
import time

import numpy as np

from pos_common.compiled import BoundEntry
from pos_common.errors import ConfigError
from pos_common.live_changes import PARAMETER_CHANGE, change_text
from pos_common.message_constants import SEVERITY_INFO, SEVERITY_WARNING
from pos_analysis.deadline import PACED_RUN_EVENT, paced_run_text
from pos_controller.law import WARNING_EVENTS
from pos_controller.safety import CAUSE_MISSED_DEADLINES, CAUSE_REFERENCE_WATCHDOG, trip
from pos_realtime.clock import (DEFAULT_SPIN_NS, monotonic_ns, set_realtime_priority,
                                 set_timer_slack_ns)
from pos_realtime.loop import (TIMING_ASKED, TIMING_HELD, TIMING_MAX_IN_ROW, TIMING_PERIOD,
                               TIMING_RUN, TIMING_SPIN, TIMING_T0, after_supervised_block,
                               kernel_of, paced_empty)
from pos_realtime.memory import ReleaseBehind
from pos_realtime.remote_link import remote_kernel_of

__all__ = ['LoopThread']

_LEAD_NS = 2_000_000
"""Step 0's deadline after the loop's first reference is in [ns]."""
_DRY_WAIT_S = 0.005
"""Wall time the loop waits for a chunk before it looks again [s]."""
_HOLD_BLOCK_STEPS = 50
"""Steps run at a time on a held setpoint (the reference dry): a chunk that comes back is
taken within this many steps."""


class LoopThread:
    """The loop thread's methods of the loop node (see the module docstring); the node
    starts :meth:`_run_loop` in a thread of its own once the run has started."""

    def _note(self, step: int, code: str, text: str, severity: int = SEVERITY_INFO) -> None:
        with self._lock:
            self._loop_events.append((step, code, text, severity))

    def _raise_priority(self, priority: int) -> None:
        """This thread on SCHED_FIFO at ``priority`` (:func:`set_realtime_priority`), or a
        warning event and log line saying why not."""
        refused = set_realtime_priority(priority)
        if refused:
            self.get_logger().warning(refused)
            self._note(0, 'realtime_priority_refused', refused, SEVERITY_WARNING)
            return
        self.get_logger().info(f"the loop's thread runs on SCHED_FIFO at priority {priority}")

    def _run_loop(self) -> None:
        try:
            self._loop()
        except Exception as error:        # the node reports it and ends with one line
            with self._lock:
                self._failure = f'the loop stopped: {type(error).__name__}: {error}'
        finally:
            if self.link is not None:
                self.link.close()
            with self._lock:
                self._loop_over = True

    def _apply_changes(self, step: int) -> None:
        """The live changes accepted so far and the schedule's entries due at ``step``, in
        their order, before step ``step`` runs."""
        self._timing[TIMING_ASKED] = 0      # before the queue is read: a change after it asks
        batches = []
        while self._changes:
            batches.append(self._changes.popleft())
        while self._schedule and self._schedule[0][0] <= step:
            _, name, value = self._schedule.popleft()
            batches.append({name: value})
        for changes in batches:
            trial = dict(self.controller_values, **changes)
            try:
                self.law.retune(trial, list(changes))
            except ConfigError as error:
                self._note(step, 'parameter_change_refused', str(error), SEVERITY_WARNING)
                continue
            for name, value in changes.items():
                self._note(step, PARAMETER_CHANGE,
                           change_text(name, self.controller_values[name], value))
            self.controller_values = trial

    def _loop(self) -> None:
        values = self.values
        total, ts = self.total_steps, self.step_period_s
        block = values['block_steps']
        period, lateness, missed = self._period_ns, self._lateness, self._missed
        io_latency = self._io_latency
        law, stage, safety, record = self.law, self.stage, self.safety, self.record
        link = self.link
        truth, measured, u = (np.empty((total, 2)) for _ in range(3))
        timing = self._timing
        # A long run's memory stays flat: the rows behind the loop go back to the kernel
        # (pos_realtime.memory); the deadline stamps once the executor published them. The
        # executor's tick releases them (the kernel runs on meanwhile).
        self._behind = (ReleaseBehind(truth, measured, u, self.reference),
                        ReleaseBehind(lateness, io_latency, missed))
        if values['bench.empty_loop']:
            supervised = False

            def run_block(start, stop):
                return paced_empty(start, stop, timing, lateness, io_latency, missed)
        elif link is None:
            kernel, supervised = kernel_of(law)
            # Called through the compiled overload's entry: numba's dispatcher would type the
            # law's, the plant's and the record's NamedTuples field by field at every block,
            # in the hand-over that delays the next block's first steps (pos_common.compiled;
            # a block's first step began 408 µs late at p50 over six 4 s MVSTC circles, 322
            # µs with it). The plant's state is a new object each time it takes a new piece
            # of noise, of the same types (StagePlant.reserve), so the entry is kept for the
            # plant object: finding it again took 4-12 ms in the hand-over (60-170 steps
            # missed every fourth block of 1000, when the pieces were 4,096 steps).
            entry = BoundEntry(kernel)

            def run_block(start, stop):
                # The noise of a block at least; the kernel returns where its noise ends.
                plant = stage.kernel_state(min(stop - start, block))
                return entry(law.state, stage.plant, start, stop, timing, self.reference,
                             law.state, truth, measured, u, lateness, io_latency, missed, plant,
                             safety, record)
        else:
            kernel, supervised = remote_kernel_of(law)
            entry = BoundEntry(kernel)
            link_state = (link.link, link.words, link.floats, link.command, link.fcommand,
                          link.sent_cum)

            def run_block(start, stop):
                return entry(law.state, safety, start, stop, *link_state, self.reference,
                             law.state, truth, measured, u, lateness, io_latency, missed, safety,
                             record, timing)
        set_timer_slack_ns(1)
        if values['cpu_affinity'] >= 0:
            os.sched_setaffinity(0, {values['cpu_affinity']})    # 0: this thread
        # The kernel loaded from numba's cache before any deadline (a zero-step call): the
        # first call of a process types it and loads it, which takes 0.1-1 s.
        run_block(0, 0)
        if values['realtime_priority']:        # after the load: a cache miss compiles
            self._raise_priority(values['realtime_priority'])
        # Step 0's deadline once r(0) and r(1) are in (the trajectory's first chunks); the
        # blocks are cut to the reference in.
        first = min(total, 1) + 1
        while self._available < first and not self._stop.is_set():
            self._wake.wait(_DRY_WAIT_S)
            self._wake.clear()
        if link is None:
            timing[TIMING_T0] = monotonic_ns() + _LEAD_NS
            timing[TIMING_SPIN] = DEFAULT_SPIN_NS
        else:
            # The stage's clock starts at the hello: step k's deadline is its t0 + k Ts.
            timing[TIMING_T0] = link.start(values['start_timeout_s'])
        timing[TIMING_PERIOD] = period
        self.get_logger().info(f'the reference is in: step 0 at t0 = {int(timing[0])} ns '
                               f'(CLOCK_MONOTONIC), period {period} ns')
        hold_steps = int(round(values['reference_hold_s'] / ts))
        max_in_row = values['max_missed_in_row']
        # A paced kernel runs until Python is needed (pos_realtime.loop._held_back) and
        # watches the missed steps itself; at pace max it runs a block at a time (no
        # deadlines: the watchdog has nothing to count).
        long_calls = period > 0
        if long_calls:
            timing[TIMING_MAX_IN_ROW] = max_in_row
        status = safety.status[0]
        done, dry_since, link_noted = 0, None, False
        stall_at = values['fault_injection.stall_at_step']
        while done < total and not status['done'] and not self._stop.is_set():
            self._apply_changes(done)
            stop = total if long_calls else min(done + block, total)
            available = self._available
            if available >= done + 2:
                if not long_calls:      # (a long call checks what is in at every step)
                    stop = min(stop, available - 1)
                dry_since = None
            else:
                # The reference ran dry: r(done + 1) has not come.
                if period == 0:
                    # Pace max: no wall clock to keep and no stage kept moving; the loop
                    # outruns the trajectory by design (and its own blocks, which the
                    # middleware delivers behind it, carry the progress the trajectory
                    # follows), so it waits; the orchestrator's stall_timeout_s ends a run
                    # whose trajectory is gone.
                    self._wake.clear()
                    if self._available < done + 2:
                        self._wake.wait(_DRY_WAIT_S)
                    continue
                stop = min(done + _HOLD_BLOCK_STEPS, total)
                with self._lock:
                    # Under the lock that a chunk takes in: either it is in before (then it
                    # is no hold), or it writes the rows after the held ones only.
                    if self._available >= done + 2:
                        continue
                    self._held_until = timing[TIMING_HELD] = stop + 1
                    self.reference[done + 1:stop + 1] = self.reference[done]
                if dry_since is None:
                    dry_since = done
                    self._note(done, 'reference_held', f'no reference for step {done + 1}: the '
                               f'setpoint of step {done} is held (reference_hold_s = '
                               f"{values['reference_hold_s']:g} s)", SEVERITY_WARNING)
                if done - dry_since >= hold_steps and not status['tripped']:
                    trip(safety, CAUSE_REFERENCE_WATCHDOG, done)
            if self._schedule and done < self._schedule[0][0] < stop:
                stop = self._schedule[0][0]        # a scheduled change lands at its step
            if done < stall_at < stop:
                stop = stall_at
            elif done == stall_at:
                # The injected fault: the thread stalls, as a preempted loop would; the steps
                # due meanwhile run late (and are missed) once it goes on.
                self._note(done, 'fault_injected', f'the loop stalls for '
                           f"{values['fault_injection.stall_s']:g} s before step {done}",
                           SEVERITY_WARNING)
                time.sleep(values['fault_injection.stall_s'])
                stall_at = -1
            ring = len(record.plant)
            while True:
                # The rows the executor has still to publish are not overwritten: with the
                # executor a ring behind, the loop waits (at a pace, its steps are missed).
                behind = min(self._plant_published, self._controller_published)
                if done + 1 - behind <= ring or self._stop.is_set():
                    break
                self._wake.wait(_DRY_WAIT_S)
                self._wake.clear()
            if not long_calls:
                stop = max(done + 1, min(stop, behind + ring))
            start = done
            done = run_block(start, stop)
            if link is not None and link.lost and not link_noted:
                link_noted = True
                self._note(done - 1, 'link_lost', link.lost_text(), SEVERITY_WARNING)
            if supervised:
                after_supervised_block(law, done, record)
            for code, text in law.take_events():
                self._note(done - 1, code, text, SEVERITY_WARNING
                           if code in WARNING_EVENTS else SEVERITY_INFO)
            if (long_calls and values['bench.empty_loop'] and max_in_row
                  and timing[TIMING_RUN] > max_in_row and not status['tripped']):
                trip(safety, CAUSE_MISSED_DEADLINES, done)     # (the empty kernel has none)
            with self._lock:
                self._done = done
        end_ns = monotonic_ns()
        self._note(max(done - 1, 0), PACED_RUN_EVENT, paced_run_text(
            done, (end_ns - int(timing[TIMING_T0])) / 1e9,
            (int(timing[TIMING_T0]) - self._start_ns) / 1e9, values['pace']))
        with self._lock:
            self._done = done


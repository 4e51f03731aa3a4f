"""Loop node: the law and the stage in one process's loop, on the wall clock.

The real-time mode of an experiment (``pace:`` in the experiment file; docs/realtime.md).
One node takes the controller's and the plant's parts (their parameters under
``controller.`` and ``plant.``: :mod:`pos_realtime.parameters`). The loop runs in its own
thread (:mod:`pos_realtime.loop_thread`), in compiled blocks of ``block_steps`` steps
without the GIL (:mod:`pos_realtime.loop`: absolute deadlines t0 + k·P on CLOCK_MONOTONIC,
P = Ts / pace); the rclpy executor in the main thread takes the reference chunks
(``/pos/reference``) and parameter changes in, and puts out the same ``/pos/plant/samples``
(PlantSamples, with the steps' lateness and missed flags) and ``/pos/controller/samples``
(ControllerSamples) blocks as the plant and controller nodes, the status (its progress,
which the trajectory node keeps ``lookahead_steps`` ahead of: set its ``plant_node`` to this
node's name), the events and ``/clock``. Nothing the executor does runs inside a block:
between blocks the loop thread takes the GIL briefly (the switch interval is lowered to
100 µs so that it gets it in time) to hand over its progress, take parameter changes and check
the watchdogs.

Between blocks, at a step boundary: live parameter changes (``ros2 param set /loop
controller.mvstc.rho 5.0``, checked at once, applied before the next block's first step,
recorded there as ``parameter_change`` events as the controller node records them) and the
``controller.retune_schedule`` entries (a block is cut at the step an entry is due). The
watchdogs (tripping :func:`pos_controller.safety.trip`): the reference ran dry — the last
setpoint is held for ``reference_hold_s``, then ``reference_watchdog``; more than
``max_missed_in_row`` missed steps in a row — ``missed_deadlines``. The run ends when the
safe ramp reached 0 V (as the ROS-free loops do), with ``safety_stop`` and
``safety_ramp_done`` events naming the cause.

The stage (``stage``): 'simulated', the plant in this process; or 'remote', the
``remote_stage`` process on its own clock at ``remote.host``:``remote.port`` (the
orchestrator starts it and sets the port), reached from the compiled blocks themselves
(:mod:`pos_realtime.remote_link`: the UDP exchange without Python or the GIL per step). Its
link's watchdog trips ``link_loss`` inside a block (a ``link_lost`` event says why: no
sample within ``remote.timeout_s``, more than ``remote.max_loss_fraction`` of the commands
lost, or the stage's own watchdog tripped). ``bench.empty_loop`` runs the deadline wait
alone in the law's place (the bench's limit).
"""

import sys
import threading
from collections import deque

import numpy as np

from pos_common.errors import ConfigError
from pos_common.events import EventReporter, Rejections
from pos_common.live_changes import REFUSED_SET, checked_schedule, refusal_text, spec_refusals
from pos_common.lockstep import (MAX_EARLY_INPUTS, EarlyInputs, ExperimentMember,
                                  expected_run_token)
from pos_common.message_constants import SEVERITY_WARNING
from pos_common.node_main import run_node
from pos_common.param_spec import check_value
from pos_common.params import NODE_OPTIONS, declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.samples import column_slices
from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_common.topics import CLOCK, CONTROLLER_SAMPLES, PLANT_SAMPLES, REFERENCE, subscribe
from pos_controller.law import outliers_text
from pos_controller.laws import make_control_law
from pos_controller.reference_buffer import chunk_problem
from pos_controller.parameters import PARAMETERS as CONTROLLER_PARAMETERS
from pos_controller.safety import (safety_state_from_values, safety_trip)
from pos_common.sample_messages import controller_samples_message, plant_samples_message
from pos_plant_sim.plant import SENSOR_LAYOUT, StagePlant, load_switch_text, plant_config
from pos_pointing_msgs.msg import ControllerSamples, PlantSamples, ReferenceChunk
from pos_realtime.clock import monotonic_ns
from pos_realtime.loop_thread import LoopThread
from pos_realtime.memory import ReleaseBehind
from pos_realtime.loop import (PLANT_COLUMNS, TIMING_ASKED, TIMING_AVAILABLE, TIMING_DONE,
                               TIMING_PUBLISHED, TIMING_RING, TIMING_STOP, kernel_of,
                               new_timing, period_ns, record_for)
from pos_realtime.parameters import (CONTROLLER_PREFIX, NODE_NAME, PARAMETERS, PLANT_PREFIX,
                                     parse_pace, section_values, stage_options)
from pos_realtime.remote_link import (RemoteLink, load_kernel, loopback_address)
from pos_realtime.seam import SimulatedStage
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

__all__ = ['LoopNode', 'main']

_VALIDATION_PERIOD_S = 1e-4
"""Ts the law and the stage are first built at, to check the parameters before the run."""
_TICK_S = 0.002
"""Period of the executor's look at the loop's progress [s]."""
_SWITCH_INTERVAL_S = 1e-4
"""CPython's thread switch interval in this process (5 ms by default): the loop thread
waits at most about this long for the GIL between blocks."""
_RING_BLOCKS = 16
"""The record's ring holds this many blocks (1.6 s at 10 kHz with blocks of 1000 steps)."""
_PLANT_SLICES = column_slices(PLANT_COLUMNS)


class LoopNode(Node, LoopThread):
    """The real-time loop (see module docstring)."""

    def __init__(self):
        super().__init__(NODE_NAME, **NODE_OPTIONS)
        self.values = declare_parameters(self, PARAMETERS)
        self.controller_values = section_values(CONTROLLER_PREFIX, self.values)
        self.plant_values = section_values(PLANT_PREFIX, self.values)
        self.pace = parse_pace(self.values['pace'])
        for name in ('fault_injection.nan_command_step', 'fault_injection.nan_diagnostic_step'):
            if self.controller_values[name] != -1:
                raise ConfigError(f"parameter '{CONTROLLER_PREFIX}{name}' = "
                                  f'{self.controller_values[name]!r}: the loop node injects '
                                  'no such fault; allowed: -1')
        law = make_control_law(self.controller_values, _VALIDATION_PERIOD_S)
        try:
            kernel_of(law)
        except ValueError:
            raise ConfigError(f"parameter '{CONTROLLER_PREFIX}control_law' = "
                              f"{self.controller_values['control_law']!r}: the loop node runs "
                              "'pid' or 'mvstc' (the open loop has no paced kernel)") from None
        self._built_law = (_VALIDATION_PERIOD_S, dict(self.controller_values), law)
        self._schedule = deque(checked_schedule(self.controller_values['retune_schedule'],
                                               CONTROLLER_PARAMETERS, CONTROLLER_PREFIX))
        layout = StagePlant(plant_config(self.plant_values, _VALIDATION_PERIOD_S, 0))
        self.remote = self.values['stage'] == 'remote'
        if self.remote:
            stage_options(self.values, _VALIDATION_PERIOD_S)    # not at pace max
            loopback_address(self.values['remote.host'], self.values['remote.port'])
            if self.values['bench.empty_loop']:
                raise ConfigError("parameter 'bench.empty_loop' = True: the empty loop runs "
                                  "with stage 'simulated' only (it has no stage)")
        self.link = None
        # The loop's kernel loaded (compiled, on a cache miss) before READY: after the start
        # signal its 1-10 s on a loaded machine counted against the orchestrator's
        # stall_timeout_s (a long test's run failed so: "no progress for 10 s").
        if self.remote:
            load_kernel(law, layout.state)
        else:
            kernel, _ = kernel_of(law)
            empty = np.zeros((0, 2))
            kernel(0, 0, new_timing(), np.zeros((1, 2)), law.state, empty,
                   empty, np.zeros((0, 2)), np.zeros(0, dtype=np.int64),
                   np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.bool_), layout.state,
                   safety_state_from_values(self.controller_values, _VALIDATION_PERIOD_S,
                                            closed_loop=True),
                   record_for(law, layout.state, 1, 1))
        self.outputs = PublisherSet(self)
        self.plant_pub = self.outputs.add(PLANT_SAMPLES, PlantSamples)
        self.controller_pub = self.outputs.add(CONTROLLER_SAMPLES, ControllerSamples)
        self.clock_pub = (self.outputs.add(CLOCK, Clock) if self.plant_values['publish_clock']
                          else None)
        self.events = EventReporter(self, self.outputs)
        self.rejections = Rejections(self.events)
        # Chunks the trajectory sends before this node's start (it may pass the start gate
        # first): kept, checked and bounded as the controller node keeps them.
        self._early_chunks = EarlyInputs(self.rejections, expected_run_token(),
                                         'a reference chunk', 'reference_token',
                                         'early_reference', MAX_EARLY_INPUTS)
        self.law = self.stage = self.safety = self.record = None
        self.run_token = 0
        self.total_steps = 0
        self.step_period_s = 0.0
        self.reference = None
        self._period_ns = 0
        self._lateness = self._io_latency = self._missed = None
        self._filled = None
        self._available = 0          # rows 0 … available − 1 of the reference are in
        self._held_until = 0         # rows below: held or passed by the loop (its lock)
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = None
        self._done = 0               # steps the loop has done (published by the loop thread)
        # The slots the running kernel shares (pos_realtime.loop.TIMING_*): the reference in,
        # the rows published, a change asked, stop; the steps it has done. Nothing is in yet.
        self._timing = new_timing()
        self._timing[TIMING_AVAILABLE] = 0
        self._behind = None          # the loop's ReleaseBehind (rows behind it, published)
        self._loop_events = []       # (step, code, text, severity) from the loop thread
        self._changes = deque()      # accepted live changes, for the loop thread
        self._loop_over = False
        self._failure = None
        self._plant_published = self._controller_published = 0
        self._progress_reported = 0
        self._clock_reported = -1
        self._trip_reported = self._ramp_reported = False
        self._outliers_reported = 0
        self._was_loaded = None
        self._timer = None
        self._start_ns = 0
        self.add_pre_set_parameters_callback(self._record_spec_refusals)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        subscribe(self, REFERENCE, ReferenceChunk, self._on_reference)
        self.member = ExperimentMember(self, self.outputs, self._on_start,
                                       start_timeout_s=self.values['start_timeout_s'])

    # -- executor side ----------------------------------------------------------------------
    def _record_spec_refusals(self, parameters):
        """rclpy's pre-set callback: a live set of a controller parameter that its spec
        refuses, while running, is a refused input in the record (as the controller node
        records it; rclpy's range check refuses it before :meth:`_on_set_parameters`); the
        parameters go on unchanged. A change the law refuses when the loop thread applies it
        is its ``parameter_change_refused`` event."""
        if self.law is not None and self.member.running and not self._loop_over:
            for name, value, reason in spec_refusals(parameters, CONTROLLER_PARAMETERS,
                                                     CONTROLLER_PREFIX):
                self.rejections.reject(self._steps_done(), REFUSED_SET,
                                       refusal_text(CONTROLLER_PREFIX + name, value, reason))
        return parameters

    def _steps_done(self) -> int:
        """Steps the loop has done: as the running kernel counts them (a paced kernel runs
        until Python is needed), or as the loop thread last handed them over."""
        return max(self._done, int(self._timing[TIMING_DONE]))

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Check a change of the controller's retunable parameters at once; the loop
        thread applies it at the next step boundary (the running kernel returns there; the
        first step it applies to records it)."""
        changes = {}
        for parameter in parameters:
            if not parameter.name.startswith(CONTROLLER_PREFIX):
                continue
            name = parameter.name[len(CONTROLLER_PREFIX):]
            if name in CONTROLLER_PARAMETERS.by_name and parameter.value != \
                    self.controller_values[name]:
                changes[name] = parameter.value
        if not changes:
            return SetParametersResult(successful=True)
        if self.law is not None and (not self.member.running or self._loop_over):
            return SetParametersResult(successful=False, reason=(
                f'the run is over (it ended at step {self._steps_done()}): a change would '
                'apply to '
                'no step'))
        try:
            for name, value in changes.items():
                check_value(CONTROLLER_PARAMETERS[name], value)
        except ConfigError as error:
            return SetParametersResult(successful=False, reason=str(error))
        if self.law is None:
            self.controller_values.update(changes)
        else:
            self._changes.append(changes)
            self._timing[TIMING_ASKED] = 1          # after the append: the loop clears it first
        return SetParametersResult(successful=True)

    def _on_start(self, signal) -> None:
        ts = signal.step_period_s
        period, values, law = self._built_law
        self._built_law = None
        if period != ts or values != self.controller_values:
            law = make_control_law(self.controller_values, ts)
        self.law = law
        config = plant_config(self.plant_values, ts, signal.seed)
        if self.remote:
            # The stage is the remote process (the same plant, started by the orchestrator);
            # a plant here only for the record's layout (its hysteresis state's width).
            self.plant = StagePlant(config)
            self.link = RemoteLink(
                (self.values['remote.host'], self.values['remote.port']), ts / self.pace,
                sum(width for _, width in PLANT_COLUMNS) + len(self.plant.state.hysteresis),
                self.values['remote.timeout_s'],
                self.values['remote.max_loss_fraction'], self.values['remote.loss_window_steps'])
        else:
            self.stage = SimulatedStage(config)
            self.plant = self.stage.plant
        self.safety = safety_state_from_values(self.controller_values, ts, closed_loop=True)
        self.total_steps = signal.total_steps
        self.step_period_s = ts
        self.run_token = self.events.run_token = signal.run_token
        self.events.step_period_s = ts
        every = self.controller_values['diagnostics_every_steps']
        # The record is a ring of RING_BLOCKS blocks (of the loop's and the sample blocks'
        # sizes): the loop does not run into rows the executor has not published yet.
        rows = _RING_BLOCKS * max(self.values['block_steps'], self.plant_values['chunk_steps'],
                                  self.controller_values['chunk_steps'])
        rows = max(1, min(rows, self.total_steps))
        self.record = record_for(law, self.plant.state, rows, every, -(-rows // every) + 1)
        self._timing[TIMING_RING] = rows
        self.reference = np.zeros((self.total_steps + 1, 2))
        self._period_ns = period_ns(ts, self.pace)
        self._lateness = np.zeros(self.total_steps, dtype=np.int64)
        self._io_latency = np.zeros(self.total_steps, dtype=np.int64)
        self._missed = np.zeros(self.total_steps, dtype=np.bool_)
        self._filled = np.zeros(self.total_steps + 1, dtype=bool)
        # Rows below the available end are never read or written again (_on_reference).
        self._filled_behind = ReleaseBehind(self._filled)
        for chunk in self._early_chunks.take():
            self._on_reference(chunk)
        self.get_logger().info(
            f'running {self.total_steps} steps at Ts = {ts:g} s, seed {signal.seed}, pace '
            f"{self.values['pace']}, stage {self.values['stage']}")
        sys.setswitchinterval(_SWITCH_INTERVAL_S)
        self._start_ns = monotonic_ns()
        self._thread = threading.Thread(target=self._run_loop, name='pos_loop', daemon=True)
        self._thread.start()
        self._timer = self.create_timer(_TICK_S, self._on_tick)

    def _on_reference(self, chunk: ReferenceChunk) -> None:
        if self.reference is None:
            self._early_chunks.keep(chunk, chunk.run_token)
            return
        if self._loop_over:
            return
        if chunk.run_token != self.run_token:
            self.rejections.reject(self._steps_done(), 'reference_token', 'a reference chunk '
                                   f'with run token {chunk.run_token} (this run: '
                                   f'{self.run_token})')
            return
        x, y = np.asarray(chunk.theta_x_rad, float), np.asarray(chunk.theta_y_rad, float)
        problem = chunk_problem(x, y)
        if problem is not None:
            self.rejections.reject(self._steps_done(), 'reference', 'the reference chunk at '
                                   f'step {chunk.start_step}: {problem}')
            return
        # Only rows at or past the reference's available end and the setpoints the loop
        # holds (a reference that ran dry): the rows before are in, or the loop has passed
        # them, or the running block reads them; writing them would race the loop and
        # fault back the pages given back behind it (pos_realtime.memory). The lock orders
        # this against the loop's decision to hold.
        with self._lock:
            floor = max(self._available, self._held_until)
            offset = max(int(chunk.start_step), floor) - int(chunk.start_step)
            start = int(chunk.start_step) + offset
            stop = min(int(chunk.start_step) + len(x), self.total_steps + 1)
            if stop <= start:
                return
            self.reference[start:stop, 0] = x[offset:offset + stop - start]
            self.reference[start:stop, 1] = y[offset:offset + stop - start]
            self._filled[start:stop] = True
            available = floor
            while available <= self.total_steps and self._filled[available]:
                available += 1
            self._available = available
            self._timing[TIMING_AVAILABLE] = available      # after the rows (x86: in order)
        self._filled_behind.release(available)
        self._wake.set()

    def _on_tick(self) -> None:
        """The loop's progress out: events, sample blocks, status, clock; the end."""
        with self._lock:
            done, over, failure = self._steps_done(), self._loop_over, self._failure
            events, self._loop_events = self._loop_events, []
        for step, code, text, severity in events:
            self.events.report(step, code, text, severity)
        self._report_safety(done)
        self._publish_plant(done, over)
        self._publish_controller(done, over)
        self._timing[TIMING_PUBLISHED] = min(self._plant_published, self._controller_published)
        if self._behind is not None and not over:
            # A long run's memory stays flat: the rows behind the loop go back to the kernel
            # (step k reads row k and r(k + 1); a held setpoint copies r(done)); the deadline
            # stamps once published. Here, not in the loop thread: a running kernel goes on.
            behind_loop, behind_published = self._behind
            behind_loop.release(done - 1)
            behind_published.release(self._plant_published)
        if isinstance(self.stage, SimulatedStage) and not over:
            self.stage.draw_ahead(self.values['block_steps'])
        if self.clock_pub is not None:
            every = self.plant_values['clock_every_steps']
            if done // every != self._clock_reported:
                self._clock_reported = done // every
                message = Clock()
                stamp_from_ns(message.clock, step_time_ns(done, self.step_period_s))
                self.clock_pub.publish(message)
        self.member.step = done
        progress = self.plant_values['progress_every_steps']
        if failure is not None:
            self._timer.cancel()
            self.member.fail(failure)
        if over:
            self._timer.cancel()
            self.rejections.report_totals(done)
            self.member.finish()
        elif done // progress != self._progress_reported // progress:
            self._progress_reported = done
            self.member.publish_state(self.member.state)

    def _report_safety(self, done: int) -> None:
        status = self.safety.status[0]
        if status['tripped'] and not self._trip_reported:
            self._trip_reported = True
            found = safety_trip(self.safety, self.step_period_s)
            self.events.report(found.step, 'safety_stop', f'safety stop: {found.line()}; the '
                               'drive ramps to 0 V', SEVERITY_WARNING)
        if status['done'] and not self._ramp_reported and self._loop_over:
            self._ramp_reported = True
            self.events.report(done - 1, 'safety_ramp_done', f'the drive is at 0 V from step '
                               f'{done - 1} on (safety stop at step '
                               f'{int(status["trip_step"])})', SEVERITY_WARNING)

    def _publish_plant(self, done: int, over: bool) -> None:
        chunk = self.plant_values['chunk_steps']
        while done - self._plant_published >= chunk or (over and done > self._plant_published):
            start = self._plant_published
            stop = min(start + chunk, done)
            self.plant_pub.publish(self._plant_message(start, stop))
            self._plant_published = stop

    def _plant_message(self, start: int, stop: int) -> PlantSamples:
        rows = self.record.plant[np.arange(start, stop) % len(self.record.plant)]
        message = plant_samples_message(rows, _PLANT_SLICES, start, self.step_period_s,
                                        self.run_token, self.plant.hysteresis_layout,
                                        SENSOR_LAYOUT)
        if self._period_ns:
            message.lateness_ns = self._lateness[start:stop].tolist()
            message.io_latency_ns = self._io_latency[start:stop].tolist()
            message.missed = self._missed[start:stop].tolist()
        for offset, now_loaded in enumerate(message.antenna_loaded):
            if self._was_loaded is not None and now_loaded != self._was_loaded:
                self.events.report(start + offset, 'antenna_load_switch', load_switch_text(
                    start + offset, self.plant.config.antenna.loaded_frequency_hz))
            self._was_loaded = now_loaded
        self.rejections.fill(message)
        return message

    def _publish_controller(self, done: int, over: bool) -> None:
        chunk = self.controller_values['chunk_steps']
        while (done - self._controller_published >= chunk
               or (over and done > self._controller_published)):
            start = self._controller_published
            stop = min(start + chunk, done)
            self.controller_pub.publish(self._controller_message(start, stop))
            self._controller_published = stop

    def _controller_message(self, start: int, stop: int) -> ControllerSamples:
        commands = self.record.command[np.arange(start, stop) % len(self.record.command)]
        every = int(self.record.every[0])
        steps = np.arange(-(-start // every) * every, stop, every)
        diagnostics = self.record.diagnostics[(steps // every) % len(self.record.diagnostics)]
        estimates = self.law.estimates()
        message = controller_samples_message(commands, steps, diagnostics, start,
                                             self.step_period_s, self.run_token,
                                             self.law.term_layout, estimates)
        outliers = 0 if estimates is None else estimates.outliers_ignored
        if outliers > self._outliers_reported:
            self._outliers_reported = outliers
            self.events.report(stop - 1, 'estimator_outliers', outliers_text(outliers),
                               SEVERITY_WARNING)
        self.rejections.fill(message, estimator_outlier=outliers)
        return message

    def close(self) -> None:
        """Stop the loop thread (a SIGINT or SIGTERM mid-run)."""
        self._stop.set()
        self._timing[TIMING_STOP] = 1
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

def main(args=None):
    return run_node(LoopNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

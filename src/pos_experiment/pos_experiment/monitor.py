"""The orchestrator's ROS side: readiness, the start signal, watching, and the no-loss check."""

import secrets
import time
from typing import Dict, List, Optional, Tuple

import rclpy
from pos_common.lockstep import own_guid_prefix, process_usage
from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_common.topics import RECORDER_STATUS, STATUS, TOPICS, relative_name, subscribe
from pos_experiment.errors import ExperimentFailed
from pos_simulation.experiment import LIVE_ROLE, ExperimentConfig
from pos_experiment.processes import NodeProcess, last_error_line
from pos_pointing_msgs.msg import ExperimentStatus

__all__ = ['RunMonitor']

_LOCKSTEP_ROLES = ('plant', 'controller', 'trajectory')
_REALTIME_ROLES = ('loop', 'trajectory')
"""The roles that run the steps: lockstep, and the real-time mode (the loop node in the
plant's and the controller's place)."""
_SPIN_S = 0.02
_PROGRESS_PERIOD_S = 5.0
_DRAIN_TIMEOUT_S = 30.0
_SILENT_S = 2.0
_SAFE_STOP_S = 10.0
"""Real-time mode: wall time the loop node is given to take the stage to its safe state
after another node (the trajectory) died, before the run is stopped [s]."""


class _Reporter:
    def __init__(self):
        self.state: Optional[int] = None
        self.step = 0
        self.seen_at = 0.0
        self.message: Optional[ExperimentStatus] = None


class RunMonitor:
    """Watches one run from the orchestrator's own node (see pos_experiment.orchestrator)."""

    def __init__(self, config: ExperimentConfig, processes: List[NodeProcess], progress,
                 run_token: int = 0):
        self.config = config
        self.processes = list(processes)     # the ones whose ending fails the run
        self.progress = progress
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('orchestrator', namespace=config.namespace or None,
                                      context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        # The live bridge only reads (no status, no start gate): not a member of the run.
        self.names = {role: spec.fully_qualified_name for role, spec in config.nodes.items()
                      if role != LIVE_ROLE}
        self.stepping = _REALTIME_ROLES if 'loop' in self.names else _LOCKSTEP_ROLES
        self.progress_role = self.stepping[0]      # whose status step is the run's progress
        self.roles = {name: role for role, name in self.names.items()}
        self.reporters: Dict[str, _Reporter] = {name: _Reporter() for name in self.roles}
        self.status_received = 0
        self.strays = 0
        self.recorder_counts: Dict[str, int] = {}
        self.run_token = run_token or secrets.randbits(63) + 1
        self.recorder_status: Optional[ExperimentStatus] = None
        subscribe(self.node, STATUS, ExperimentStatus, self._on_status)
        subscribe(self.node, RECORDER_STATUS, ExperimentStatus, self._on_recorder_status)
        self.status_pub = self.node.create_publisher(ExperimentStatus, relative_name(STATUS),
                                                     TOPICS[STATUS].qos)
        # In its statuses, so the members count the orchestrator's readers as the run's own
        # (not foreign) when they name who holds a publish back.
        self.guid_prefix = list(own_guid_prefix(self.node))
        self.started_at = 0.0
        self._deferred: Optional[Tuple[str, float]] = None
        self.warnings: List[str] = []      # what went wrong that does not fail the run

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    # -- callbacks ------------------------------------------------------------------------
    def _on_status(self, message: ExperimentStatus) -> None:
        # Statuses of another run (a replayed bag, a stray publisher with a member's name)
        # do not count: every member the orchestrator started carries this run's token.
        if message.run_token != self.run_token:
            self.strays += 1
            return
        self.status_received += 1
        if (message.reporter == self.node.get_fully_qualified_name()
                and message.state == ExperimentStatus.STATE_FINISHED):
            self.result_received = True
        reporter = self.reporters.get(message.reporter)
        if reporter is None:
            return
        reporter.state = message.state
        reporter.step = message.step
        reporter.seen_at = time.monotonic()
        reporter.message = message

    def _on_recorder_status(self, message: ExperimentStatus) -> None:
        if message.reporter == self.names['recorder'] and message.run_token == self.run_token:
            self.recorder_counts = dict(zip(message.topics, message.message_counts, strict=True))
            self.recorder_status = message

    # -- checks ---------------------------------------------------------------------------
    def _spin(self) -> None:
        self.executor.spin_once(timeout_sec=_SPIN_S)

    def _check_processes(self, phase: str) -> None:
        for process in list(self.processes):
            code = process.poll()
            if code is not None and process.role == LIVE_ROLE and phase == 'run':
                # A view of the run, not a part of it: the run goes on without it.
                self.processes.remove(process)
                self.warnings.append(f"the live bridge (pid {process.pid}) exited with code "
                                     f'{code}: {last_error_line(process.log_path)}')
                continue
            if code is not None:
                step = self.reporters[self.names[self.progress_role]].step
                detail = last_error_line(process.log_path)
                where = f'at step {step}' if phase == 'run' else 'during start-up'
                text = (f"node '{process.role}' (pid {process.pid}) exited with code {code} "
                        f'{where}' + (f': {detail}' if detail else ''))
                if phase == 'run' and self._loop_stops_safely(process.role):
                    # The real-time loop keeps the stage moving: it holds, then ramps to
                    # 0 V on its own watchdog (pos_realtime.loop_node); the run ends then.
                    if self._deferred is None:
                        self._deferred = (text, time.monotonic())
                    continue
                raise ExperimentFailed(text)

    def _loop_stops_safely(self, role: str) -> bool:
        """Whether the loop node still runs and will take the stage to its safe state
        itself after ``role``'s process died — or has done so already: a loop that holds
        0.05 s and ramps in 2 ms can finish before the death is seen, and its last blocks
        and events must still reach the recording before the run fails."""
        if 'loop' not in self.names or role in ('loop', 'recorder'):
            return False
        return self._loop_running() or self.reporters[self.names['loop']].state == \
            ExperimentStatus.STATE_FINISHED

    def _loop_running(self) -> bool:
        """Whether the loop node is (or is about to be) running its steps: READY counts, as
        a node sends its first RUNNING status with its first heartbeat (0.5 s after the
        start), and a trajectory may die before that."""
        loop = self.reporters[self.names['loop']]
        return loop.state in (ExperimentStatus.STATE_READY, ExperimentStatus.STATE_RUNNING)

    def _check_deferred(self) -> None:
        """After a node died in the real-time mode: once the loop node has finished (its
        safe stop done, its last blocks recorded) or after _SAFE_STOP_S, the run fails."""
        if self._deferred is None:
            return
        text, since = self._deferred
        loop = self.reporters[self.names['loop']]
        if self._loop_running() and time.monotonic() - since < _SAFE_STOP_S:
            return
        if loop.state == ExperimentStatus.STATE_FINISHED:
            # Its last blocks and its safe stop's events recorded before the run ends. The
            # recorder's first counts may not have come yet (it reports them every so often,
            # and the loop can stop within a second of the start): no counts is not "all in".
            counts = dict(zip(loop.message.topics, loop.message.message_counts, strict=True))
            deadline = time.monotonic() + _DRAIN_TIMEOUT_S
            while time.monotonic() < deadline and (not self.recorder_counts or any(
                    self.recorder_counts.get(topic, 0) < count for topic, count in counts.items()
                    if topic in self.recorder_counts)):
                self._spin()
        raise ExperimentFailed(text)

    def _check_failed(self) -> None:
        for name, reporter in self.reporters.items():
            if reporter.state == ExperimentStatus.STATE_FAILED:
                raise ExperimentFailed(f"node '{self.roles[name]}' failed: "
                                       f'{reporter.message.message}')

    def wait_ready(self) -> None:
        """Until every node has reported READY (or later)."""
        deadline = time.monotonic() + self.config.startup_timeout_s
        while True:
            self._spin()
            self._check_processes('start-up')
            waiting = [self.roles[n] for n, r in self.reporters.items() if r.state is None]
            if not waiting:
                return
            if time.monotonic() > deadline:
                raise ExperimentFailed(
                    f"node '{waiting[0]}' did not report ready within "
                    f'{self.config.startup_timeout_s:g} s')

    def _status(self, state: int) -> ExperimentStatus:
        """The orchestrator's status in ``state``, with the experiment's identity."""
        status = ExperimentStatus()
        status.run_token = self.run_token
        status.reporter = self.node.get_fully_qualified_name()
        status.experiment = self.config.name
        status.state = state
        status.total_steps = self.config.total_steps
        status.step_period_s = self.config.sample_period_s
        status.seed = self.config.seed
        status.guid_prefix = self.guid_prefix
        return status

    def start(self) -> None:
        """Publish the start signal once the orchestrator's writer reaches every reader."""
        deadline = time.monotonic() + self.config.startup_timeout_s
        status_topic = self.status_pub.topic_name
        while (self.status_pub.get_subscription_count()
               < self.node.count_subscribers(status_topic)):
            self._spin()
            self._check_processes('start-up')
            if time.monotonic() > deadline:
                raise ExperimentFailed('start signal: status readers did not match in time')
        signal = self._status(ExperimentStatus.STATE_RUNNING)
        signal.nodes = sorted(self.roles)
        stamp_from_ns(signal.header.stamp, 0)
        self.status_pub.publish(signal)
        self.started_at = time.monotonic()
        for reporter in self.reporters.values():
            reporter.seen_at = self.started_at

    def _print_progress(self, step: int) -> None:
        if self.progress is None:
            return
        total = self.config.total_steps
        wall = time.monotonic() - self.started_at
        simulated = step * self.config.sample_period_s
        rate = simulated / wall if wall > 0 else 0.0
        print(f'[{self.config.name}] step {step}/{total} ({100 * step / total:.0f} %)  '
              f'sim {simulated:.2f} s  wall {wall:.1f} s  real-time factor {rate:.3f}',
              file=self.progress, flush=True)

    def wait_finished(self) -> None:
        """Until plant, controller and trajectory (or the loop node and the trajectory)
        report FINISHED; abort on any stall."""
        plant = self.reporters[self.names[self.progress_role]]
        last_step, last_progress = -1, time.monotonic()
        next_print = time.monotonic() + _PROGRESS_PERIOD_S
        stall = self.config.stall_timeout_s
        lockstep = [self.names[r] for r in self.stepping]
        while True:
            self._spin()
            self._check_processes('run')
            self._check_failed()
            self._check_deferred()
            now = time.monotonic()
            if self._deferred is not None:
                continue                 # the dead node's silence is known; the loop stops
            if all(self.reporters[n].state == ExperimentStatus.STATE_FINISHED
                   for n in lockstep):
                self._print_progress(self.config.total_steps)
                return
            if (plant.state == ExperimentStatus.STATE_FINISHED
                    and plant.step < self.config.total_steps):
                # The loop node ends where its safe ramp reached 0 V (a safety stop, as the
                # ROS-free loop does): the run is over; the trajectory, which publishes as
                # far ahead of it as it went, never reaches the end.
                self._print_progress(plant.step)
                return
            if plant.step != last_step:
                last_step, last_progress = plant.step, now
            silent = sorted((self.reporters[n].seen_at, n) for n in lockstep
                            if self.reporters[n].state != ExperimentStatus.STATE_FINISHED)
            if silent and now - silent[0][0] > stall:
                raise ExperimentFailed(self._silent_text(silent[0], now, plant.step))
            if now - last_progress > stall:
                # Healthy nodes send a heartbeat every 0.5 s: one silent for several of
                # those is the one the lockstep waits on.
                if silent and now - silent[0][0] > _SILENT_S:
                    raise ExperimentFailed(self._silent_text(silent[0], now, plant.step))
                raise ExperimentFailed(f'lockstep stalled at step {plant.step}: no progress '
                                       f'for {stall:g} s')
            if now >= next_print:
                self._print_progress(plant.step)
                next_print = now + _PROGRESS_PERIOD_S

    def _silent_text(self, silent, now: float, step: int) -> str:
        seen_at, name = silent
        return (f"node '{self.roles[name]}' stopped responding (no status for "
                f'{now - seen_at:.1f} s) at step {step}')

    def publish_result(self, wall_time_s: float) -> None:
        """Record the run's wall time and real-time factor: a FINISHED status of the
        orchestrator's own, which the recorder stores like every status."""
        result = self._status(ExperimentStatus.STATE_FINISHED)
        result.step = self.config.total_steps
        result.wall_time_s = float(wall_time_s)
        simulated = self.config.total_steps * self.config.sample_period_s
        result.real_time_factor = simulated / wall_time_s if wall_time_s > 0 else 0.0
        result.cpu_time_s, result.peak_rss_bytes = process_usage()
        stamp_from_ns(result.header.stamp, step_time_ns(self.config.total_steps,
                                                        self.config.sample_period_s))
        self.result_received = False
        self.status_pub.publish(result)
        # The no-loss check counts the statuses the orchestrator received; wait for this one
        # too, or the recorder could be stopped before it holds it.
        deadline = time.monotonic() + _DRAIN_TIMEOUT_S
        while not self.result_received and time.monotonic() < deadline:
            self._spin()

    def expected_counts(self) -> Dict[str, int]:
        """Messages per recorded topic the recorder must hold: what the publishers reported
        sending, and, for /pos/status, every status message the orchestrator itself
        received. Topics the recorder does not record (the per-step lockstep topics, whose
        samples it holds in blocks) are not counted."""
        expected: Dict[str, int] = {}
        for name in (self.names[r] for r in self.stepping):
            message = self.reporters[name].message
            for topic, count in zip(message.topics, message.message_counts, strict=True):
                expected[topic] = expected.get(topic, 0) + int(count)
        expected[STATUS] = self.status_received
        return {topic: count for topic, count in expected.items()
                if topic in self.recorder_counts}

    def wait_recorded(self) -> Dict[str, str]:
        """Until the recorder holds every message; return what is missing (topic -> text).

        The recorder counts only this run's messages where they carry its token; on a topic
        without one (``/clock``) a stranger's message makes its count exceed the nodes':
        foreign, not lost, and the recording tells it as such
        (:func:`pos_analysis.signals.foreign_messages`)."""
        deadline = time.monotonic() + _DRAIN_TIMEOUT_S
        while True:
            self._spin()
            self._check_processes('run')
            self._check_deferred()      # a node that died after the loop's safe stop
            expected = self.expected_counts()
            missing = {topic: f'recorded {self.recorder_counts.get(topic, 0)} of {count}'
                       for topic, count in expected.items()
                       if self.recorder_counts.get(topic, 0) < count}
            if not missing and self.recorder_counts:
                return {}
            if time.monotonic() > deadline:
                return missing or {'(all)': 'the recorder never reported its counts'}

    def usage(self) -> Dict[str, Tuple[float, int]]:
        """(CPU time [s], peak RSS [bytes]) of each node's process, from its last status."""
        result = {}
        for name, reporter in self.reporters.items():
            message = reporter.message
            if name == self.names['recorder']:
                message = self.recorder_status
            if message is not None:
                result[self.roles[name]] = (message.cpu_time_s, int(message.peak_rss_bytes))
        return result

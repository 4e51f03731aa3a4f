"""Runs an experiment: nodes as separate processes, lockstep in simulated time, a recording.

Sequence (each step bounded by a timeout, each failure one line naming the node):

1. start every node of the experiment file as its own process, with its params file and a
   generated overrides file (run-specific values: the bag path, the experiment's
   configuration stored in the bag); in the real-time mode with the loop node's ``stage``
   'remote', first the ``remote_stage`` process (not a node: :func:`remote_stage_plan`),
   whose port the loop node is given, and which is stopped last;
2. wait until every node reports READY on ``/pos/status``;
3. publish the start signal (run length, Ts, seed, the list of nodes): each node waits until
   its writers are matched with every reader in the graph, then the plant publishes step 0;
4. watch: a node process that exits, a node that stops sending heartbeats, a FAILED status,
   or no step progress for ``stall_timeout_s`` aborts the run; progress is printed;
5. when plant, controller and trajectory report FINISHED, wait until the recorder has
   received every message they report having published, then stop all nodes by PID
   (SIGINT, escalating), so the bag is finalised;
6. summarise from the bag (the metrics the experiment file asks for) and draw the plots
   into the run directory's ``plots/``.

On any abort the nodes are still stopped by PID and the recording made so far is closed.
What each process is given: :mod:`pos_experiment.run_plan`; signals during a run:
:mod:`pos_experiment.interrupts`.
"""

import json
import os
import secrets
import shutil
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import yaml

from pos_common.env import apply_suite_environment
from pos_common.lockstep import RUN_TOKEN_VARIABLE
from pos_common.node_main import EXIT_CONFIG_ERROR
from pos_experiment.errors import ExperimentFailed
from pos_simulation.errors import ExperimentConfigError
from pos_simulation.experiment import LIVE_ROLE, LOOP_ROLE, ExperimentConfig
from pos_experiment.interrupts import (INTERRUPTED, STOP_SIGNALS, InterruptSignals,
                                       signals_deferred)
from pos_experiment.processes import NodeProcess, last_error_line, stop_together
from pos_experiment.run_plan import (REMOTE_STAGE_ROLE, STAGE_START_TIMEOUT_S, RemoteStagePlan,
                                     dump_params_file, realtime_config, remote_stage_plan,
                                     MODEL_RECORD_PREFIX, model_files, resolve_executable,
                                     suite_version)
from pos_analysis.plots import write_plots
from pos_analysis.summary import RunSummary, analyse_recording, format_summary

__all__ = ['InterruptSignals', 'INTERRUPTED', 'Orchestrator', 'RunResult', 'resolve_executable',
           'dump_params_file', 'signals_deferred', 'STOP_SIGNALS', 'realtime_config',
           'RemoteStagePlan', 'remote_stage_plan', 'REMOTE_STAGE_ROLE']

@dataclass
class RunResult:
    """Outcome of a run."""

    run_dir: Path
    bag_dir: Path
    summary: Optional[RunSummary]
    failure: Optional[str] = None
    wall_time_s: float = 0.0
    lost: Dict[str, str] = field(default_factory=dict)
    started: bool = True
    plots: List[Path] = field(default_factory=list)
    usage: Dict[str, Tuple[float, int]] = field(default_factory=dict)
    """(CPU time [s], peak RSS [bytes]) per node role, from the nodes' last statuses."""
    safety_stop: Optional[str] = None
    """The controller's safety stop, if any: 'at t = … s: <cause> …' (its events)."""

    @property
    def ok(self) -> bool:
        return self.failure is None and not self.lost


def _without_clock(role: str, spec) -> Dict[str, object]:
    """Overrides that keep a run off the global ``/clock`` (``publish_clock: false``): the
    plant (or the loop node) does not publish it, the recorder does not record it (another
    run's clock would be all it got)."""
    if role == 'plant':
        return {'publish_clock': False}
    if role == LOOP_ROLE:
        return {'plant.publish_clock': False}
    if role != 'recorder':
        return {}
    from pos_common.topics import CLOCK
    from pos_recording.recorder_parameters import PARAMETERS as RECORDER_PARAMETERS
    values = spec.values(RECORDER_PARAMETERS)
    excluded = values['exclude_regex']
    return {'topics': [t for t in values['topics'] if t != CLOCK] or [''],
            'exclude_regex': f'^{CLOCK}$' + (f'|(?:{excluded})' if excluded else '')}


def _run_token(config: ExperimentConfig) -> int:
    """The run's token: ``POS_RUN_TOKEN`` from the environment if set (external nodes were
    started with it), else a fresh random one.

    Raises
    ------
    ExperimentConfigError
        An external node, and no token to share with it; or a token that is no number.
    """
    given = os.environ.get(RUN_TOKEN_VARIABLE, '')
    if given:
        if not given.isdigit() or not 0 < int(given) < 2**63:
            raise ExperimentConfigError(f'environment {RUN_TOKEN_VARIABLE} = {given!r}: '
                                        'expected an integer in [1, 2^63)')
        return int(given)
    external = [role for role, spec in config.nodes.items() if spec.external]
    if external:
        raise ExperimentConfigError(
            f'experiment {config.name!r}: nodes.{external[0]} is external: set '
            f'{RUN_TOKEN_VARIABLE} to a number, here and in its environment, so that it joins '
            'this run')
    return secrets.randbits(63) + 1


class Orchestrator:
    """Runs one experiment (see module docstring).

    Parameters
    ----------
    config : ExperimentConfig
    progress : file-like, optional
        Where progress lines go (stderr by default); None for quiet.
    plots : bool
        Whether to draw ``plots/`` at the end (``summarize --plots`` draws them later from
        the bag alone).
    """

    def __init__(self, config: ExperimentConfig, progress=sys.stderr, plots: bool = True):
        self.source_config = config       # as the file says (recorded with the run)
        config = self.config = realtime_config(config) if config.pace is not None else config
        self.progress = progress
        self.plots = plots
        self.processes: List[NodeProcess] = []
        self.remote = remote_stage_plan(config) if config.pace is not None else None
        self.stage: Optional[NodeProcess] = None     # the remote stage, not a node
        self.stage_port = 0
        self.run_token = 0          # the run's token (POS_RUN_TOKEN), drawn when it starts
        _run_token(config)          # an external node without a token: refused here, at once
        self.executables = {role: resolve_executable(spec.package, spec.executable)
                            for role, spec in config.nodes.items()}

    # -- set-up ---------------------------------------------------------------------------
    def _make_run_dir(self) -> Path:
        stamp = datetime.now(timezone.utc).strftime('%Y%m%d-%H%M%S')
        run_dir = self.config.output_dir / f'{self.config.name}-{stamp}'
        suffix = 1
        while run_dir.exists():
            suffix += 1
            run_dir = self.config.output_dir / f'{self.config.name}-{stamp}-{suffix}'
        (run_dir / 'logs').mkdir(parents=True)
        return run_dir

    def _recorded_configuration(self) -> Dict[str, str]:
        # experiment.yaml is the configuration as run (file plus command-line overrides);
        # experiment.source.yaml the file as written.
        files = {'experiment.yaml': self.config.effective_text,
                 'experiment.source.yaml': self.config.source_text,
                 'seed': str(self.config.seed), 'suite_version': suite_version(),
                 'run_token': str(self.run_token), 'namespace': self.config.namespace}
        for role, spec in self.source_config.nodes.items():
            for index, params_file in enumerate(spec.params_files):
                name = f'params/{role}.yaml' if index == 0 else f'params/{role}.{index}.yaml'
                files[name] = params_file.read_text(encoding='utf-8')
            if spec.parameters:
                files[f'overrides/{role}.yaml'] = yaml.safe_dump(spec.parameters)
        # The model files themselves, not only their paths: a re-run or a reader of the bag
        # needs them when the files have moved or changed (the model key's is a controller's).
        for key, path in model_files(self.source_config).items():
            try:
                files[MODEL_RECORD_PREFIX + key] = path.read_text(encoding='utf-8')
            except (OSError, UnicodeDecodeError):
                pass          # not a model file: the node refuses it, with its one line
        return files

    def _command(self, role: str, run_dir: Path, bag_dir: Path) -> List[str]:
        spec = self.config.nodes[role]
        name = spec.name
        overrides = dict(spec.parameters)
        if not self.config.publish_clock:
            overrides.update(_without_clock(role, spec))
        if role == 'controller' and self.config.switchable:
            overrides['switchable'] = True
        if role == LOOP_ROLE and self.config.switchable:
            overrides['controller.switchable'] = True
        if role == LIVE_ROLE and 'parameter_nodes' not in overrides:
            # Foxglove's Parameters panel shows the law's: the loop node's in real time.
            law = self.config.nodes.get(LOOP_ROLE) or self.config.nodes['controller']
            overrides['parameter_nodes'] = [law.fully_qualified_name]
        if role == 'recorder':
            overrides['bag_path'] = str(bag_dir)
            overrides['metadata_json'] = json.dumps(self._recorded_configuration())
        command = [str(self.executables[role]), '--ros-args', '-r', f'__node:={name}']
        if spec.nice:
            command = ['nice', '-n', str(spec.nice), *command]    # exec'ed: the same PID
        if role == LOOP_ROLE and self.stage_port:
            overrides['remote.port'] = self.stage_port
        if self.config.namespace:
            command += ['-r', f'__ns:={self.config.namespace}']
        for params_file in spec.params_files:
            command += ['--params-file', str(params_file)]
        if overrides:
            path = run_dir / 'logs' / f'{role}.overrides.yaml'
            path.write_text(dump_params_file(
                {spec.fully_qualified_name: {'ros__parameters': overrides}}), encoding='utf-8')
            command += ['--params-file', str(path)]
        return command

    # -- the remote stage ------------------------------------------------------------------
    def _start_stage(self, run_dir: Path, run_token: int) -> None:
        """Start the remote stage (before the nodes: the loop node is told its port) and
        wait until it says where it listens.

        Raises
        ------
        ExperimentFailed
            It exits or does not say within its start-up timeout.
        """
        logs = run_dir / 'logs'
        plant_params = logs / f'{REMOTE_STAGE_ROLE}.plant.yaml'
        plant_params.write_text(dump_params_file(
            {'/**': {'ros__parameters': dict(self.remote.plant_values)}}), encoding='utf-8')
        command = self.remote.command(resolve_executable('pos_realtime', 'remote_stage'),
                                      plant_params, logs / f'{REMOTE_STAGE_ROLE}.npz')
        log = logs / f'{REMOTE_STAGE_ROLE}.log'
        with signals_deferred(block=False):
            self.stage = NodeProcess(REMOTE_STAGE_ROLE, command, log,
                                     environment={**os.environ,
                                                  RUN_TOKEN_VARIABLE: str(run_token)})
        deadline = time.monotonic() + STAGE_START_TIMEOUT_S
        marker = 'remote_stage: listening on '
        while time.monotonic() < deadline:
            text = log.read_text(errors='replace')
            if marker in text:
                self.stage_port = int(text.split(marker, 1)[1].split()[0].rsplit(':', 1)[1])
                return
            code = self.stage.poll()
            if code is not None:
                raise ExperimentFailed(f'the remote stage exited with code {code}: '
                                       f'{last_error_line(log)}')
            time.sleep(0.02)
        raise ExperimentFailed(f'the remote stage did not say where it listens within '
                               f'{STAGE_START_TIMEOUT_S:g} s (log: {log})')

    def _stop_stage(self) -> None:
        """Stop the remote stage after the nodes: first the time its own watchdog takes
        from the loop's last command to 0 V (as a stage whose host is gone does), then
        SIGTERM (it ramps whatever drive it still holds to 0 V, writes its report, ends)."""
        if self.stage is None:
            return
        if self.stage.poll() is None:
            drive_limit = float(self.remote.plant_values['u_limit_v'])
            time.sleep(self.remote.watchdog_s(drive_limit) + 0.1)
        stop_together([self.stage])

    # -- run -------------------------------------------------------------------------------
    def run(self) -> RunResult:
        """Run the experiment; never leaves a node process behind."""
        apply_suite_environment()
        run_token = self.run_token = _run_token(self.config)
        run_dir = self._make_run_dir()
        bag_dir = run_dir / self.config.name
        wall_start = time.monotonic()
        failure = None
        lost: Dict[str, str] = {}
        monitor = None
        started = False
        try:
            if self.remote is not None:
                self._start_stage(run_dir, run_token)
            for role in ('recorder', *[r for r in self.config.nodes if r != 'recorder']):
                if self.config.nodes[role].external:
                    continue
                command = self._command(role, run_dir, bag_dir)
                with signals_deferred(block=False):   # started is listed, to be stopped
                    self.processes.append(NodeProcess(
                        role, command, run_dir / 'logs' / f'{role}.log',
                        environment={**os.environ, RUN_TOKEN_VARIABLE: str(run_token)}))
            from pos_experiment.monitor import RunMonitor
            monitor = RunMonitor(self.config, self.processes, self.progress, run_token)
            monitor.wait_ready()
            started = True
            monitor.start()
            monitor.wait_finished()
            lost = monitor.wait_recorded()
            if not lost:
                monitor.publish_result(time.monotonic() - wall_start)
                lost = monitor.wait_recorded()
        except ExperimentFailed as error:
            failure = str(error)
        except KeyboardInterrupt:
            failure = INTERRUPTED
        finally:
            with signals_deferred():       # every node is stopped, whatever arrives now
                # The recorder first (it closes the bag on what the run published), then
                # the other nodes together.
                recorder = [p for p in self.processes if p.role == 'recorder']
                codes = {**stop_together(recorder),
                         **stop_together([p for p in self.processes if p.role != 'recorder'])}
                self._stop_stage()
                usage = {}
                if monitor is not None:
                    usage = monitor.usage()
                    monitor.close()
        wall = time.monotonic() - wall_start
        if failure is not None and not started:
            if any(code == EXIT_CONFIG_ERROR for code in codes.values()):
                # A bad parameter: nothing ran, so nothing half-written stays behind.
                shutil.rmtree(run_dir, ignore_errors=True)
            else:
                failure += f' (logs: {run_dir / "logs"})'
            return RunResult(run_dir, bag_dir, None, failure, wall, started=False)
        recorder_code = codes.get('recorder')
        if recorder_code not in (0, None) and failure is None:
            failure = (f"node 'recorder' exited with code {recorder_code}: "
                       f"{last_error_line(run_dir / 'logs' / 'recorder.log')}")
        summary = None
        plots: List[Path] = []
        stop = None
        try:
            stop = safety_stop(bag_dir, self.config.sample_period_s)
        except Exception as error:  # a damaged bag must not hide the run's own failure
            failure = failure or f'cannot read the events of the recording: {error}'
        try:
            summary, traces = analyse_recording(bag_dir, self.config.report_window_s,
                                                self.config.metrics)
        except Exception as error:  # a damaged bag must not hide the run's own failure
            failure = failure or f'cannot summarise the recording: {error}'
        if summary is not None and summary.steps > 1 and self.plots:
            try:
                plots = write_plots(traces, summary, run_dir / 'plots')
            except Exception as error:  # plots are a view: never lose the run over them
                summary.notes.append(f'plots         not drawn: {error}')
        if summary is not None:
            if summary.wall_time_s is None:   # no result status recorded (a failed run)
                summary.wall_time_s = wall
                simulated = summary.steps * self.config.sample_period_s
                summary.real_time_factor = simulated / wall if wall > 0 else float('nan')
            # Foreign messages: the recording's account (pos_analysis.signals.foreign_messages),
            # as summarize prints it from the same bag.
            for topic, text in lost.items():
                summary.notes.append(f'LOST          {topic}: {text}')
            for text in (monitor.warnings if monitor is not None else []):
                summary.notes.append(f'WARNING       {text}')
            if not lost and failure is None:
                summary.notes.append('complete      the recording holds every message the '
                                     'nodes published (counts checked per topic)')
            document = summary.as_dict()
            # The recorder's usage comes from its live status (it cannot record its own end).
            if 'recorder' in usage:
                cpu, rss = usage['recorder']
                document['processes']['recorder'] = {'cpu_time_s': cpu, 'peak_rss_bytes': rss}
            (run_dir / 'summary.yaml').write_text(
                yaml.safe_dump(document, sort_keys=False), encoding='utf-8')
        return RunResult(run_dir, bag_dir, summary, failure, wall, lost, plots=plots,
                         usage=usage, safety_stop=stop)


def safety_stop(bag_dir: Path, sample_period_s: float) -> Optional[str]:
    """'at t = … s: <cause> (axis, value), the drive at 0 V from t = … s' from the
    controller's ``safety_stop`` and ``safety_ramp_done`` events in the recording, or
    None when the safety step did not trip."""
    from pos_recording.bag import BagReader
    trip = done = None
    for item in BagReader(bag_dir).messages(['/pos/events']):
        code = item.message.code
        if code == 'safety_stop' and trip is None:
            trip = item.message
        elif code == 'safety_ramp_done' and done is None:
            done = item.message
    if trip is None:
        return None
    # The event's text: 'safety stop: <cause> (axis …, … urad) at t = … s (step …); …'
    cause = trip.text.removeprefix('safety stop: ').split(' at t = ')[0]
    line = f'at t = {trip.step * sample_period_s:.4f} s: {cause}'
    if done is not None:
        line += f', the drive at 0 V from t = {done.step * sample_period_s:.4f} s'
    return line


def print_result(result: RunResult, stream=sys.stdout) -> None:
    if result.summary is not None:
        print(format_summary(result.summary), file=stream)
        for plot in result.plots:
            print(f'plot          {plot}', file=stream)
        print(f'run directory {result.run_dir}', file=stream)

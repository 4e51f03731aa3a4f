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
"""

import json
import os
import secrets
import shutil
import signal
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import yaml

from pos_common.env import apply_suite_environment
from pos_common.lockstep import RUN_TOKEN_VARIABLE
from pos_common.node_main import EXIT_CONFIG_ERROR
from pos_experiment.errors import ExperimentFailed
from pos_simulation.errors import ExperimentConfigError
from pos_common.errors import ConfigError
from pos_simulation.experiment import LIVE_ROLE, LOOP_ROLE, ExperimentConfig, NodeSpec
from pos_experiment.processes import NodeProcess, last_error_line, stop_together
from pos_analysis.plots import write_plots
from pos_analysis.summary import RunSummary, analyse_recording, format_summary

__all__ = ['InterruptSignals', 'INTERRUPTED', 'Orchestrator', 'RunResult', 'resolve_executable',
           'dump_params_file', 'signals_deferred', 'STOP_SIGNALS', 'realtime_config',
           'RemoteStagePlan', 'remote_stage_plan', 'REMOTE_STAGE_ROLE']

INTERRUPTED = 'interrupted by the user'
"""The failure of a run stopped by SIGINT (Ctrl-C) or SIGTERM (the nodes are stopped, the
bag closed)."""


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class InterruptSignals:
    """While active, SIGTERM stops a run as Ctrl-C does (the orchestrator's clean stop:
    nodes stopped, bag closed); ``exit_status`` is then 128 + the signal (130, 143).

    Only the first signal interrupts: a second one (a Ctrl-C pressed twice, a SIGTERM after
    a SIGINT) is noted and does not cut the clean stop short; it could otherwise land after
    the first had ended the run and before :func:`signals_deferred` holds signals off.
    SIGKILL still ends the orchestrator at once."""

    def __init__(self):
        self.received = []
        self._previous = {}

    def __enter__(self):
        def on_signal(number, frame):
            self.received.append(number)
            if len(self.received) == 1:
                raise KeyboardInterrupt
        self._previous = {number: signal.signal(number, on_signal) for number in STOP_SIGNALS}
        return self

    def __exit__(self, *exc):
        for number, handler in self._previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)
        return False

    @property
    def exit_status(self) -> int:
        return 128 + (self.received[0] if self.received else signal.SIGINT)


@contextmanager
def signals_deferred(block: bool = True):
    """SIGINT and SIGTERM held off while the nodes are started or stopped, and taken as
    usual afterwards: each node is in a process group of its own, so one that a signal kept
    the orchestrator from stopping would run on (a second Ctrl-C during the clean stop did
    that).

    The signals are blocked in this thread (``pthread_sigmask``; not with ``block=False``,
    while a node is started, as a child inherits the mask and would not see its own SIGINT).
    Blocking alone does not hold them off: the middleware's threads do not block them, the
    kernel hands the signal to one of those, and Python runs its handler in the main thread
    all the same. So the handlers are replaced too, by one that notes the signal; on
    leaving, the previous handlers are back and each signal noted is raised again, once.
    Handlers run in the main thread only: in another, nothing needs deferring.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted = []
    previous = {number: signal.signal(number, lambda number, frame: noted.append(number))
                for number in STOP_SIGNALS}
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS) if block else None
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)   # a pending one: taken now
        for number in dict.fromkeys(noted):
            signal.raise_signal(number)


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


def resolve_executable(package: str, executable: str) -> Path:
    """``<prefix>/lib/<package>/<executable>`` from the ament index."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise ExperimentConfigError(f"package '{package}' is not installed (is the workspace "
                                    'built and its environment set up?)') from None
    path = prefix / 'lib' / package / executable
    if not path.is_file():
        raise ExperimentConfigError(f"executable '{executable}' not found in {path.parent}")
    return path


class _QuotingDumper(yaml.SafeDumper):
    """Quotes every string: rcl's params-file parser reads a bare y, n, on, off as booleans."""


_QuotingDumper.add_representer(
    str, lambda dumper, text: dumper.represent_scalar('tag:yaml.org,2002:str', text, style="'"))


def dump_params_file(document: dict) -> str:
    """A ROS 2 params file whose strings stay strings for rcl's parser."""
    return yaml.dump(document, Dumper=_QuotingDumper)


def _suite_version() -> str:
    import subprocess
    try:
        return subprocess.run(['git', 'describe', '--always', '--dirty', '--tags'],
                              capture_output=True, text=True, timeout=5,
                              cwd=Path(__file__).resolve().parent).stdout.strip() or 'unknown'
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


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
    from pos_common.param_spec import params_file_values
    from pos_common.topics import CLOCK
    from pos_recording.recorder_parameters import PARAMETERS as RECORDER_PARAMETERS
    values = params_file_values(list(spec.params_files), spec.fully_qualified_name,
                                RECORDER_PARAMETERS, spec.parameters)
    excluded = values['exclude_regex']
    return {'topics': [t for t in values['topics'] if t != CLOCK] or [''],
            'exclude_regex': f'^{CLOCK}$' + (f'|(?:{excluded})' if excluded else '')}


def realtime_config(config: ExperimentConfig) -> ExperimentConfig:
    """The experiment as the real-time mode runs it: the loop node (role ``loop``) in the
    plant's and the controller's place, with their parameters as their params files and
    overrides give them (under ``plant.`` and ``controller.``:
    :mod:`pos_realtime.parameters`) and the pace; the trajectory follows the loop node's
    progress (its ``plant_node``), or, at pace max, publishes the whole reference at once.

    Raises
    ------
    ExperimentConfigError
        A params file of the plant or the controller that its node would refuse.
    """
    from pos_common.param_spec import params_file_values
    from pos_controller.parameters import PARAMETERS as CONTROLLER_PARAMETERS
    from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
    from pos_realtime.parameters import CONTROLLER_PREFIX, PLANT_PREFIX, prefixed_values
    nodes = dict(config.nodes)
    plant, controller = nodes.pop('plant'), nodes.pop('controller')
    try:
        values = {
            **prefixed_values(PLANT_PREFIX, params_file_values(
                list(plant.params_files), plant.fully_qualified_name, PLANT_PARAMETERS,
                plant.parameters)),
            **prefixed_values(CONTROLLER_PREFIX, params_file_values(
                list(controller.params_files), controller.fully_qualified_name,
                CONTROLLER_PARAMETERS, controller.parameters))}
    except ConfigError as error:
        raise ExperimentConfigError(f'{config.source_path}: {error}') from None
    loop = nodes.pop(LOOP_ROLE, None) or NodeSpec(LOOP_ROLE, 'pos_realtime', 'loop_node', (),
                                                  namespace=config.namespace)
    # The lists ROS cannot take empty, as the nodes' own params files give them.
    values = {name: value for name, value in values.items() if value != []}
    nodes[LOOP_ROLE] = replace(loop, parameters={**values, **loop.parameters,
                                                 'pace': config.pace})
    trajectory = nodes['trajectory']
    following = {'plant_node': loop.name}
    if config.pace == 'max':
        # As fast as it goes: the whole reference at the start. Following the loop's
        # status, the trajectory lags a loop that outruns the middleware carrying it.
        following['lookahead_steps'] = config.total_steps + 1
    nodes['trajectory'] = replace(trajectory, parameters={**trajectory.parameters,
                                                          **following})
    return replace(config, nodes=nodes)


REMOTE_STAGE_ROLE = 'remote_stage'
"""The remote stage process's name in the run directory's logs (``remote_stage.log``, its
``--report`` ``remote_stage.npz``)."""
_STAGE_START_TIMEOUT_S = 60.0
"""Wall time the remote stage may take to say where it listens [s]."""


@dataclass(frozen=True)
class RemoteStagePlan:
    """The remote stage the loop node drives (its ``stage`` parameter 'remote'): the plant's
    values as the loop node has them (``plant.*``, so both run the same plant), the stage's
    options (``remote.stage.*``: :class:`pos_realtime.remote_stage.StageOptions`) and the
    run's seed."""

    plant_values: Dict[str, object]
    options: object
    seed: int

    def command(self, executable: Path, plant_params: Path, report: Path) -> List[str]:
        """The stage process's command line (on 127.0.0.1, any free port: it says which)."""
        from pos_realtime.remote_stage import STAGE_OPTION_NAMES
        command = [str(executable), '--host', '127.0.0.1', '--port', '0', '--seed',
                   str(self.seed), '--plant-params', str(plant_params), '--report',
                   str(report)]
        for name in STAGE_OPTION_NAMES:
            command += ['--' + name.replace('_', '-'), repr(getattr(self.options, name))]
        return command

    def watchdog_s(self, drive_limit_v: float) -> float:
        """How long the stage's own watchdog takes from the last command to 0 V [s]."""
        return self.options.link_timeout_s + drive_limit_v / self.options.ramp_v_per_s


def remote_stage_plan(config: ExperimentConfig) -> Optional[RemoteStagePlan]:
    """The remote stage of a real-time experiment (:func:`realtime_config`'s) whose loop
    node's ``stage`` is 'remote', or None.

    Raises
    ------
    ExperimentConfigError
        A remote stage at pace max, or a stage option it refuses.
    """
    from pos_common.param_spec import params_file_values
    from pos_realtime.parameters import (PARAMETERS as LOOP_PARAMETERS, PLANT_PREFIX,
                                         section_values, stage_options)
    loop = config.nodes.get(LOOP_ROLE)
    if loop is None:
        return None
    try:
        values = params_file_values(list(loop.params_files), loop.fully_qualified_name,
                                    LOOP_PARAMETERS, loop.parameters)
        if values['stage'] != 'remote':
            return None
        options = stage_options(values, config.sample_period_s)
    except ConfigError as error:
        raise ExperimentConfigError(f'{config.source_path}: {error}') from None
    return RemoteStagePlan(section_values(PLANT_PREFIX, values), options, config.seed)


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
                 'seed': str(self.config.seed), 'suite_version': _suite_version(),
                 'run_token': str(self.run_token), 'namespace': self.config.namespace}
        for role, spec in self.source_config.nodes.items():
            for index, params_file in enumerate(spec.params_files):
                name = f'params/{role}.yaml' if index == 0 else f'params/{role}.{index}.yaml'
                files[name] = params_file.read_text(encoding='utf-8')
            if spec.parameters:
                files[f'overrides/{role}.yaml'] = yaml.safe_dump(spec.parameters)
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
        deadline = time.monotonic() + _STAGE_START_TIMEOUT_S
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
                               f'{_STAGE_START_TIMEOUT_S:g} s (log: {log})')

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

"""Experiment files: what to run, for how long, and where the recording goes (ROS-free).

An experiment file is YAML (``yaml.safe_load``)::

    experiment:
      name: circle_pid                # names the run directory and the bag
      duration_s: 4.0                 # simulated time; total steps = duration / Ts
      sample_period_s: 1.0e-4         # Ts, given to every node with the start signal
      seed: 1                         # carried in the start signal and the recording
      output_dir: runs                # relative to the experiment file's directory's parent
      report_window_s: [1.0, 4.0]     # window of the summary's error statistics
      stall_timeout_s: 10.0           # no progress (or a silent node) this long: abort
      switchable: false               # a PID run under MVSTC's supervisor (law switchable
                                      # while running); MVSTC runs always are
      metrics: {tracking: {}}         # what the summary reports (pos_analysis.settings)
      namespace: ''                   # ROS namespace of every node and topic ('' none);
                                      # /clock stays global, so a namespaced run publishes
      publish_clock: true             # it only if this says true (default: no namespace)
      expect: completes               # or stopped_safely: the run is expected to end in
                                      # the safe state (pos_controller.safety), its result
      pace: realtime                  # optional: the real-time mode (docs/realtime.md):
                                      # the loop node (pos_realtime) runs law and stage in
                                      # one process on the wall clock instead of the plant
                                      # and controller nodes in lockstep; realtime, max (as
                                      # fast as it goes) or a factor (0.1: 10x slower)
      model: runs/stage.yaml          # optional: the stage-model file (identify's output;
                                      # a path or package://...) the controllers start
                                      # from: MVSTC's initial model (the controller's
                                      # mvstc.model_file, or mvstc.loaded_model_file if
                                      # the file describes the loaded stage); default Eq. 27
      nodes:
        plant:      {package: pos_plant_sim,  executable: plant_node,
                     params_file: config/plant.yaml}
        controller: {package: pos_controller, executable: controller_node,
                     params_file: config/controller_pid.yaml}
        trajectory: {package: pos_trajectory, executable: trajectory_node,
                     params_file: config/trajectory_circle.yaml,
                     parameters: {amplitude_urad: 600.0}}     # optional overrides
        # params_file may be a list: later files override earlier ones, as with ros2 run;
        # external: true — started by someone else (another host) with the run's token in
        # POS_RUN_TOKEN (run_experiment then needs the same one); not for the recorder
        recorder:   {package: pos_experiment, executable: recorder_node,
                     params_file: config/recorder.yaml}

A run made shorter or longer than the file says (``overrides`` with ``duration_s``, e.g.
``run_experiment --duration-s``) cuts the file's ``report_window_s`` to the run, or takes
the default window of the new duration if nothing of it is left.

Relative paths (params files, output directory) are resolved against the project root,
taken as the parent of the experiment file's ``config/`` directory, or else the file's own
directory. A params file not found there is looked up in the share directory of the node's
package, where ``colcon build`` installs the shipped ones (``share/pos_plant_sim/config/
plant.yaml``); ``{package: pos_plant_sim, file: config/plant.yaml}`` and
``package://pos_plant_sim/config/plant.yaml`` name an installed file explicitly. The
shipped experiments are installed too (``share/pos_experiment/config/experiments/``), and
``run_experiment circle_pid`` runs one from any directory; its output directory is then
relative to the current directory. Roles ``plant``, ``controller``, ``trajectory`` and
``recorder`` are required.
"""

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

import yaml

from pos_analysis.settings import metric_settings
from pos_common.param_spec import params_file_values, real_number, shown
from pos_common.topic_names import normalize_namespace
from pos_simulation.errors import ExperimentConfigError

__all__ = ['NodeSpec', 'ExperimentConfig', 'load_experiment', 'REQUIRED_ROLES',
           'package_share', 'package_path', 'find_experiment', 'PACKAGE_SCHEME',
           'EXPECTATIONS', 'LOOP_ROLE', 'LIVE_ROLE', 'with_live', 'MODEL_PARAMETERS']

REQUIRED_ROLES = ('plant', 'controller', 'trajectory', 'recorder')
LOOP_ROLE = 'loop'
"""The optional role of the real-time mode's loop node (with ``pace``: its package,
executable and own parameters; plant and controller give theirs)."""
LIVE_ROLE = 'live'
"""The optional role of the live bridge (``pos_live``'s ``live_bridge``: the run served to
Foxglove, docs/live.md). Not a member of the run: it only reads, like a tool on the graph;
``run_experiment --live`` adds it with its defaults (127.0.0.1:8765)."""
MOVED_EXECUTABLES = {('pos_experiment', 'recorder_node'): 'pos_recording',
                     ('pos_experiment', 'replay_node'): 'pos_recording'}
"""(package, executable) of experiment files (and recordings) made before the packages were
split by job → the package that holds the executable now."""
PACKAGE_SCHEME = 'package://'
_NODE_KEYS = {'package', 'executable', 'params_file', 'parameters', 'node_name', 'external',
              'nice'}
DEFAULT_NICE = {LIVE_ROLE: 10}
"""A node's niceness by role unless its entry gives ``nice`` (else 0): the live bridge, a
watcher, yields the cores to the loop (measured, docs/realtime.md: the loop's p99.9
lateness beside it halved)."""
_TOP_KEYS = {'name', 'duration_s', 'sample_period_s', 'seed', 'output_dir', 'report_window_s',
             'stall_timeout_s', 'startup_timeout_s', 'nodes', 'metrics', 'switchable',
             'security', 'namespace', 'publish_clock', 'expect', 'pace', 'model'}
EXPECTATIONS = ('completes', 'stopped_safely')
"""What an experiment is expected to do: run to its end, or be stopped by the safety step
(its ramp to 0 V done) — then "stopped safely at t = …" is its result, not a failure."""


@dataclass(frozen=True)
class NodeSpec:
    """One node process of an experiment."""

    role: str
    package: str
    executable: str
    params_files: Tuple[Path, ...]
    parameters: Dict[str, Any] = field(default_factory=dict)
    node_name: str = ''
    namespace: str = ''           # the experiment's (normalized: '' or '/a/b')
    external: bool = False
    """Started by someone else (on another host, say), with the run's token in its
    environment (``POS_RUN_TOKEN``): the orchestrator waits for it and starts the run with
    it, but does not start or stop its process."""
    nice: int = 0
    """Added to the niceness the orchestrator starts the process with (0–19; ``nice -n``)."""

    @property
    def name(self) -> str:
        return self.node_name or self.role

    @property
    def fully_qualified_name(self) -> str:
        return self.namespace + '/' + self.name

    def values(self, specs, extra: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
        """Every parameter of ``specs`` (a ``SpecTable``) as this node will read it: its
        params files in order, then its overrides, then ``extra``; ConfigError (one line)
        where the node would refuse a value."""
        return params_file_values(list(self.params_files), self.fully_qualified_name, specs,
                                  {**self.parameters, **(extra or {})})


@dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment file (see module docstring). Times in s."""

    name: str
    duration_s: float
    sample_period_s: float
    seed: int
    output_dir: Path
    report_window_s: Tuple[float, float]
    stall_timeout_s: float
    startup_timeout_s: float
    nodes: Dict[str, NodeSpec]
    source_path: Path
    source_text: str
    effective_text: str = ''
    metrics: Dict[str, Dict[str, Any]] = field(default_factory=lambda: {'tracking': {}})
    switchable: bool = False
    namespace: str = ''
    """ROS namespace of the nodes and their topics, normalized ('' or ``/a/b``)."""
    publish_clock: bool = True
    """Whether the plant publishes the global ``/clock`` (and the recorder records it)."""
    expect: str = 'completes'
    """One of :data:`EXPECTATIONS`."""
    pace: Optional[str] = None
    """None: lockstep (the plant and controller nodes); else the real-time mode's pace
    ('realtime', 'max' or a factor > 0 as text), run by the loop node."""
    model_file: Optional[Path] = None
    """The stage-model file of ``model`` (None: Eq. 27), given to the controller as
    ``mvstc.model_file`` or ``mvstc.loaded_model_file`` (:data:`MODEL_PARAMETERS`)."""

    @property
    def total_steps(self) -> int:
        return int(round(self.duration_s / self.sample_period_s))


def _unknown_keys(mapping: dict, allowed) -> list:
    """Keys of ``mapping`` not in ``allowed``, sorted (YAML keys need not be strings)."""
    return sorted((key for key in mapping if key not in allowed), key=repr)


def _number(section: dict, key: str, default, low: float, high: float, where: str) -> float:
    value = section.get(key, default)
    number = real_number(value)
    if number is None or math.isnan(number):
        raise ExperimentConfigError(f'{where}: {key} = {shown(value)}: expected a number in '
                                    f'({low:g}, {high:g}]')
    if not low < number <= high:
        raise ExperimentConfigError(f'{where}: {key} = {shown(value)}: allowed '
                                    f'({low:g}, {high:g}]')
    return number


def _window(value) -> Optional[Tuple[float, float]]:
    """``report_window_s`` as two floats, or None if it is no pair of numbers."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        return None
    numbers = tuple(real_number(w) for w in value)
    return None if None in numbers else numbers


def _project_root(path: Path) -> Path:
    for parent in path.resolve().parents:
        if parent.name == 'config':
            return parent.parent
    return path.resolve().parent


def find_experiment(given) -> Path:
    """The experiment file ``given`` names: a path, ``package://<package>/<path>``, or the
    bare name of an experiment installed with ``pos_experiment`` (``circle_pid`` →
    ``share/pos_experiment/config/experiments/circle_pid.yaml``)."""
    text = str(given)
    installed = package_path(text, 'experiment')
    if installed is not None:
        return installed
    path = Path(text)
    if path.exists() or '/' in text or text.endswith(('.yaml', '.yml')):
        return path
    candidate = package_share('pos_experiment', f'experiment {text!r}') / 'config' / \
        'experiments' / f'{text}.yaml'
    return candidate if candidate.is_file() else path


def _installed_experiment(root: Path) -> bool:
    """Whether ``root`` is pos_experiment's installed share directory (an experiment
    shipped with the suite, run from anywhere)."""
    try:
        return root.samefile(package_share('pos_experiment', ''))
    except (ExperimentConfigError, OSError):
        return False


def load_experiment(path, overrides: Optional[Dict[str, Any]] = None) -> ExperimentConfig:
    """Read and validate an experiment file; ``overrides`` replace top-level keys.

    ``path`` may also be ``package://...`` or an installed experiment's bare name
    (:func:`find_experiment`).

    Raises
    ------
    ExperimentConfigError
        With one line naming the file, the key, the value and what is allowed.
    """
    path = find_experiment(path)
    try:
        text = path.read_text(encoding='utf-8')
        document = yaml.safe_load(text)
    except OSError as error:
        raise ExperimentConfigError(f'{path}: cannot read ({error.strerror})') from None
    except UnicodeDecodeError as error:
        raise ExperimentConfigError(f'{path}: not UTF-8 text (byte {error.start})') from None
    except yaml.YAMLError as error:
        raise ExperimentConfigError(f'{path}: not valid YAML ({error})'.replace('\n', ' ')
                                    ) from None
    except ValueError as error:
        # Python's own limit: an integer of more than 4300 digits (int_max_str_digits).
        raise ExperimentConfigError(f'{path}: a value YAML cannot read ({error})'.replace(
            '\n', ' ')) from None
    if not isinstance(document, dict) or not isinstance(document.get('experiment'), dict):
        raise ExperimentConfigError(f"{path}: expected a mapping with key 'experiment'")
    section = dict(document['experiment'])
    section.update(overrides or {})
    where = str(path)
    unknown = _unknown_keys(section, _TOP_KEYS)
    if unknown:
        raise ExperimentConfigError(f"{where}: unknown key '{unknown[0]}'; allowed: "
                                    + ', '.join(sorted(_TOP_KEYS)))
    name = section.get('name', path.stem)
    if not isinstance(name, str) or not name.replace('_', '').replace('-', '').isalnum():
        raise ExperimentConfigError(f'{where}: name = {name!r}: letters, digits, _ and - only')
    duration = _number(section, 'duration_s', None, 0.0, 86400.0, where)
    period = _number(section, 'sample_period_s', 1e-4, 0.0, 0.01, where)
    steps = duration / period
    if not 0.5 <= steps < 2.0**63:
        # round(steps) is the run's length: at least one step, and a uint64 in the messages
        # (a denormal period gives inf, which round() cannot take).
        raise ExperimentConfigError(
            f'{where}: duration_s / sample_period_s = {duration:g} / {period:g} = {steps:g} '
            'steps: allowed 1 to 2^63 - 1 steps')
    seed = section.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ExperimentConfigError(f'{where}: seed = {shown(seed)}: an integer in [0, 2^63)')
    stall = _number(section, 'stall_timeout_s', 10.0, 0.0, 3600.0, where)
    startup = _number(section, 'startup_timeout_s', 60.0, 0.0, 3600.0, where)
    default_window = [min(1.0, duration / 4), duration]
    window = section.get('report_window_s', default_window)
    overrides = overrides or {}
    numbers = _window(window)
    if 'duration_s' in overrides and 'report_window_s' not in overrides and numbers:
        # A run made shorter or longer than the file says: the file's window is cut to the
        # run, or, if nothing of it is left, the default window of the new duration.
        window = [window[0], min(window[1], duration)]
        if not window[0] < window[1]:
            window = default_window
        section['report_window_s'] = list(window)
        numbers = _window(window)
    if numbers is None or not 0 <= numbers[0] < numbers[1] or numbers[0] >= duration:
        raise ExperimentConfigError(
            f'{where}: report_window_s = {shown(window)}: expected [start, end] with '
            f'0 <= start < end and start < duration_s = {duration:g}')
    security = section.get('security', False)
    if security is not False:
        raise ExperimentConfigError(
            f'{where}: security = {security!r}: DDS Security (SROS2) needs Fast DDS built '
            "with -DSECURITY=ON, and the pinned ROS wheels are not (README, 'Secure mode'): "
            'the suite cannot run a secured experiment; allowed: false')
    switchable = section.get('switchable', False)
    if not isinstance(switchable, bool):
        raise ExperimentConfigError(f'{where}: switchable = {switchable!r}: expected true or '
                                    'false')
    namespace = section.get('namespace', '')
    try:
        if not isinstance(namespace, str):
            raise ValueError(f'{namespace!r} is not a string')
        namespace = normalize_namespace(namespace)
    except ValueError as error:
        raise ExperimentConfigError(f'{where}: namespace = {section.get("namespace")!r}: '
                                    f'{error}') from None
    publish_clock = section.get('publish_clock', not namespace)
    if not isinstance(publish_clock, bool):
        raise ExperimentConfigError(f'{where}: publish_clock = {publish_clock!r}: expected '
                                    'true or false')
    expect = section.get('expect', 'completes')
    if not isinstance(expect, str) or expect not in EXPECTATIONS:
        raise ExperimentConfigError(f'{where}: expect = {shown(expect)}: allowed '
                                    + ', '.join(EXPECTATIONS))
    pace = _pace(section.get('pace'), where)
    root = _project_root(path)
    output_dir = Path(section.get('output_dir', 'runs'))
    if not output_dir.is_absolute():
        # Never into the install tree: an installed experiment writes below the current
        # directory.
        output_dir = (Path.cwd() if _installed_experiment(root) else root) / output_dir
    nodes = _load_nodes(section.get('nodes'), root, where, namespace)
    if pace is None and LOOP_ROLE in nodes:
        raise ExperimentConfigError(f'{where}: nodes.{LOOP_ROLE} is the real-time mode\'s '
                                    'loop node: give pace (realtime, max or a factor) to run '
                                    'it, or remove it')
    if pace is not None:
        external = [role for role in ('plant', 'controller') if nodes[role].external]
        if external:
            raise ExperimentConfigError(
                f'{where}: pace = {section["pace"]!r} with nodes.{external[0]}.external: true:'
                ' the real-time mode runs plant and controller in the loop node, in one '
                'process; allowed: no pace, or external: false')
    metrics = metric_settings(section.get('metrics'), where)
    model_file = None
    if 'model' in section:
        model_file, nodes = _with_model(section['model'], root, nodes, where)
    return ExperimentConfig(name, duration, period, seed, output_dir,
                            numbers, stall, startup, nodes,
                            path.resolve(), text,
                            yaml.safe_dump({'experiment': section}, sort_keys=False), metrics,
                            switchable, namespace, publish_clock, expect, pace, model_file)


MODEL_PARAMETERS = {False: 'mvstc.model_file', True: 'mvstc.loaded_model_file'}
"""The controller parameter an experiment's ``model`` sets, by whether the file describes
the loaded stage (``model.stage.antenna_mounted``)."""


def _with_model(given, root: Path, nodes: Dict[str, NodeSpec], where: str
                ) -> Tuple[Path, Dict[str, NodeSpec]]:
    """The ``model`` key's file (a path relative to the project root, absolute, or
    ``package://``), checked (:func:`pos_stage_model.model_file.load_model_file`), and the
    nodes with the controller's parameter set to it."""
    from pos_stage_model.errors import StageModelError
    from pos_stage_model.model_file import load_model_file
    if not isinstance(given, str) or not given:
        raise ExperimentConfigError(f'{where}: model = {shown(given)}: expected the path of a '
                                    f'stage-model file or {PACKAGE_SCHEME}<package>/<path>')
    path = package_path(given, f'{where}: model') or Path(given)
    if not path.is_absolute():
        path = root / path
    if not path.is_file():
        raise ExperimentConfigError(f'{where}: model = {str(path)!r}: no such file')
    try:
        mounted = load_model_file(path).antenna_mounted
    except StageModelError as error:
        raise ExperimentConfigError(f'{where}: model: {error}') from None
    name = MODEL_PARAMETERS[mounted]
    controller = nodes['controller']
    if name in controller.parameters:
        raise ExperimentConfigError(
            f'{where}: model = {given!r} and nodes.controller.parameters.{name} = '
            f'{controller.parameters[name]!r}: give the model once')
    parameters = {**controller.parameters, name: str(path.resolve())}
    return path.resolve(), {**nodes, 'controller': replace(controller, parameters=parameters)}


def _pace(value, where: str) -> Optional[str]:
    """The ``pace`` key as the loop node's parameter text, or None (lockstep)."""
    if value is None:
        return None
    if value in ('realtime', 'max'):
        return value
    number = real_number(value)
    if isinstance(value, bool) or number is None or not 0 < number < math.inf:
        raise ExperimentConfigError(f"{where}: pace = {shown(value)}: allowed 'realtime', "
                                    "'max' or a factor > 0 (0.1: ten times slower than real "
                                    'time)')
    return repr(float(number))


def package_share(package: str, where: str) -> Path:
    """The installed ``share/<package>`` directory (ament index)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError, LookupError):
        raise ExperimentConfigError(f'{where}: package {package!r} is not installed (not in '
                                    'the ament index: build the workspace and source '
                                    'install/setup.bash)') from None


def package_path(text: str, where: str) -> Optional[Path]:
    """``package://<package>/<path>`` → the installed file; None for any other text."""
    if not text.startswith(PACKAGE_SCHEME):
        return None
    package, _, inside = text[len(PACKAGE_SCHEME):].partition('/')
    if not package or not inside:
        raise ExperimentConfigError(f'{where} = {text!r}: expected '
                                    f'{PACKAGE_SCHEME}<package>/<path in its share directory>')
    return package_share(package, where) / inside


def _params_file(item, node_package: str, root: Path, where: str) -> Path:
    """One params file of a node entry: ``{package: P, file: F}``, ``package://P/F``, an
    absolute path, or a path relative to the project root, else to the share directory of
    the node's package (where ``colcon build`` installs the shipped params files)."""
    if isinstance(item, dict):
        unknown = _unknown_keys(item, {'package', 'file'})
        if unknown or not all(isinstance(item.get(k), str) and item.get(k)
                              for k in ('package', 'file')):
            raise ExperimentConfigError(f'{where} = {item!r}: expected {{package: <package>, '
                                        'file: <path in its share directory>}')
        path = package_share(item['package'], where) / item['file']
    elif isinstance(item, str) and item:
        path = package_path(item, where) or Path(item)
        if not path.is_absolute():
            path = root / item
            if not path.is_file():
                installed = package_share(node_package, where) / item
                path = installed if installed.is_file() else path
    else:
        raise ExperimentConfigError(f'{where} = {item!r}: expected a path, package://<package>/'
                                    '<path>, {package: ..., file: ...} or a list of them')
    if not path.is_file():
        raise ExperimentConfigError(f'{where} = {str(path)!r}: no such file')
    return path


def _load_nodes(nodes, root: Path, where: str, namespace: str = '') -> Dict[str, NodeSpec]:
    if not isinstance(nodes, dict):
        raise ExperimentConfigError(f"{where}: 'nodes' must map roles to node entries")
    missing = [role for role in REQUIRED_ROLES if role not in nodes]
    if missing:
        raise ExperimentConfigError(f"{where}: nodes: role '{missing[0]}' is missing; "
                                    f"required: {', '.join(REQUIRED_ROLES)}")
    specs = {}
    for role, entry in nodes.items():
        if not isinstance(entry, dict):
            raise ExperimentConfigError(f'{where}: nodes.{role}: expected a mapping')
        unknown = _unknown_keys(entry, _NODE_KEYS)
        if unknown:
            raise ExperimentConfigError(f"{where}: nodes.{role}: unknown key '{unknown[0]}'; "
                                        f"allowed: {', '.join(sorted(_NODE_KEYS))}")
        for key in ('package', 'executable'):
            if not isinstance(entry.get(key), str) or not entry[key]:
                raise ExperimentConfigError(f'{where}: nodes.{role}.{key} is required')
        given = entry.get('params_file')
        given = [] if given is None else given if isinstance(given, list) else [given]
        package = MOVED_EXECUTABLES.get((entry['package'], entry['executable']),
                                        entry['package'])
        params_files = [_params_file(item, package, root, f'{where}: nodes.{role}.params_file')
                        for item in given]
        parameters = entry.get('parameters') or {}
        if not isinstance(parameters, dict):
            raise ExperimentConfigError(f'{where}: nodes.{role}.parameters: expected a mapping')
        external = entry.get('external', False)
        if not isinstance(external, bool) or (external and role == 'recorder'):
            raise ExperimentConfigError(
                f'{where}: nodes.{role}.external = {external!r}: expected true or false'
                + (' (the recorder is always started by the orchestrator: it writes the '
                   "run's bag)" if role == 'recorder' else ''))
        nice = entry.get('nice', DEFAULT_NICE.get(role, 0))
        if isinstance(nice, bool) or not isinstance(nice, int) or not 0 <= nice <= 19:
            raise ExperimentConfigError(f'{where}: nodes.{role}.nice = {shown(nice)}: expected '
                                        'an integer from 0 to 19 (added to its niceness)')
        specs[role] = NodeSpec(role, package, entry['executable'], tuple(params_files),
                               dict(parameters), str(entry.get('node_name', '')), namespace,
                               external, nice)
    return specs


def with_live(config: ExperimentConfig) -> ExperimentConfig:
    """``config`` with the live bridge (:data:`LIVE_ROLE`) at its defaults, unless the file
    names one already."""
    if LIVE_ROLE in config.nodes:
        return config
    spec = NodeSpec(LIVE_ROLE, 'pos_live', 'live_bridge', (), {}, 'live_bridge',
                    config.namespace, nice=DEFAULT_NICE[LIVE_ROLE])
    return replace(config, nodes={**config.nodes, LIVE_ROLE: spec})

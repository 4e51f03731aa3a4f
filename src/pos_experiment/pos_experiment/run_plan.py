"""What the orchestrator gives a run's processes: executables, params files, the real-time plan.

The node executables from the ament index (:func:`resolve_executable`), params files rcl
reads as written (:func:`dump_params_file`), the experiment as the real-time mode runs it
(:func:`realtime_config`: the loop node in the plant's and the controller's place), the
remote stage it may drive (:func:`remote_stage_plan`) and the stage-model files it reads
(:func:`model_files`, recorded with the run). ROS-free (the ament index is a file lookup).
"""

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Dict, List, Optional

import yaml

from pos_common.errors import ConfigError
from pos_simulation.errors import ExperimentConfigError
from pos_simulation.experiment import LOOP_ROLE, ExperimentConfig, NodeSpec

__all__ = ['resolve_executable', 'dump_params_file', 'suite_version', 'realtime_config',
           'RemoteStagePlan', 'remote_stage_plan', 'REMOTE_STAGE_ROLE', 'STAGE_START_TIMEOUT_S',
           'model_files', 'MODEL_RECORD_PREFIX']

MODEL_RECORD_PREFIX = 'models/'
"""Where the run's record keeps each stage-model file it read: ``models/<role>/<parameter>``."""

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


def suite_version() -> str:
    """``git describe`` of the suite's sources ('unknown' outside a checkout)."""
    import subprocess
    try:
        return subprocess.run(['git', 'describe', '--always', '--dirty', '--tags'],
                              capture_output=True, text=True, timeout=5,
                              cwd=Path(__file__).resolve().parent).stdout.strip() or 'unknown'
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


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
    from pos_controller.parameters import PARAMETERS as CONTROLLER_PARAMETERS
    from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
    from pos_realtime.parameters import CONTROLLER_PREFIX, PLANT_PREFIX, prefixed_values
    nodes = dict(config.nodes)
    plant, controller = nodes.pop('plant'), nodes.pop('controller')
    try:
        values = {**prefixed_values(PLANT_PREFIX, plant.values(PLANT_PARAMETERS)),
                  **prefixed_values(CONTROLLER_PREFIX,
                                    controller.values(CONTROLLER_PARAMETERS))}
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
STAGE_START_TIMEOUT_S = 60.0
"""Wall time the remote stage may take to say where it listens [s]."""


@dataclass(frozen=True)
class RemoteStagePlan:
    """The remote stage the loop node drives (its ``stage`` parameter 'remote'): the plant's
    values as the loop node has them (``plant.*``, so both run the same plant), the stage's
    options (``remote.stage.*``: :class:`pos_realtime.stage_protocol.StageOptions`) and the
    run's seed."""

    plant_values: Dict[str, object]
    options: object
    seed: int

    def command(self, executable: Path, plant_params: Path, report: Path) -> List[str]:
        """The stage process's command line (on 127.0.0.1, any free port: it says which)."""
        from pos_realtime.stage_protocol import STAGE_OPTION_NAMES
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
    from pos_realtime.parameters import (PARAMETERS as LOOP_PARAMETERS, PLANT_PREFIX,
                                         section_values, stage_options)
    loop = config.nodes.get(LOOP_ROLE)
    if loop is None:
        return None
    try:
        values = loop.values(LOOP_PARAMETERS)
        if values['stage'] != 'remote':
            return None
        options = stage_options(values, config.sample_period_s)
    except ConfigError as error:
        raise ExperimentConfigError(f'{config.source_path}: {error}') from None
    return RemoteStagePlan(section_values(PLANT_PREFIX, values), options, config.seed)


def model_files(config: ExperimentConfig) -> Dict[str, Path]:
    """The stage-model files the run's plant and controller read, by
    ``'<role>/<parameter>'`` (``'controller/mvstc.model_file'``), from their params files and
    overrides as the nodes will read them; nodes of other packages and external nodes are
    skipped (their parameters are not the suite's to read), and so are nodes whose
    parameters are bad (the node refuses them itself)."""
    from pos_controller.parameters import PARAMETERS as CONTROLLER_PARAMETERS
    from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
    found = {}
    for role, package, specs in (('plant', 'pos_plant_sim', PLANT_PARAMETERS),
                                 ('controller', 'pos_controller', CONTROLLER_PARAMETERS)):
        node = config.nodes.get(role)
        if node is None or node.external or node.package != package:
            continue
        try:
            values = node.values(specs)
        except ConfigError:
            continue      # the node refuses its own parameters, with its one line (exit 2)
        for name, value in values.items():
            if name.endswith('model_file') and value:
                found[f'{role}/{name}'] = Path(value)
    return found



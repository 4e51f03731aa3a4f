"""The packages keep to their layers (docs/architecture.md), read from the source's imports.

Layers, lowest first: messages (``pos_pointing_msgs``); ``pos_stage_model``;
``pos_common``; the cores with their nodes (``pos_trajectory``, ``pos_plant_sim``,
``pos_controller``, ``pos_recording``, ``pos_analysis``) and the structure's design beside
them (``pos_design``); the ROS-free
loop (``pos_simulation``: experiment files, the loop, the sweeps, the offline PID design) and
the real-time core beside it (``pos_realtime``: the paced loop, the hardware seam);
``pos_experiment`` (the orchestrator) on top. Every package in ``src/`` has its layer here:
a new one fails until it is placed. A package imports only packages below it (and
``pos_analysis`` the ROS-free bag reader of ``pos_recording`` beside it, ``pos_realtime``
the lockstep loop's step parts of ``pos_simulation`` beside it); no module imports
another package's node; the ROS-free packages and modules never import rclpy or a message
package, not even through another module (a ROS-free package's own ``*_node`` module
excepted: ``pos_realtime.loop_node`` puts the real-time core on ROS); a control law's tests
never import the orchestrator.
"""

import ast
from pathlib import Path
from typing import Dict, Iterable, List, Set

import pytest

from harness import ROOT

LAYERS = {
    'pos_pointing_msgs': 0,
    'pos_stage_model': 1,
    'pos_common': 2,
    'pos_trajectory': 3, 'pos_plant_sim': 3, 'pos_controller': 3, 'pos_recording': 3,
    'pos_analysis': 3, 'pos_design': 3,
    'pos_simulation': 4, 'pos_realtime': 4, 'pos_live': 4,
    'pos_experiment': 5,
}
"""Every package of ``src/`` and its layer (0: messages, no Python of its own)."""
SIDEWAYS = {('pos_analysis', 'pos_recording'), ('pos_realtime', 'pos_simulation')}
"""Same-layer imports allowed: (importer, imported). The paced loop takes the lockstep
loop's step parts (``record_step``, ``drive_step``), so the two run one step."""
LAW_TESTS = ('test_pid.py', 'test_rls.py', 'test_mvstc.py', 'test_kernels.py',
             'test_simulation.py', 'test_fallback.py')
"""The control laws' tests (ROS-free): they run the laws and the ROS-free loop, never the
orchestrator."""

ROS = ('rclpy', 'rcl_interfaces', 'rosgraph_msgs', 'std_msgs', 'std_srvs', 'builtin_interfaces',
       'pos_pointing_msgs')
"""What a ROS-free module must not reach. ``ament_index_python`` is allowed: a pure-Python
file lookup (where a package is installed, for ``package://`` params files), no middleware."""
ROS_FREE_PACKAGES = ('pos_stage_model', 'pos_design', 'pos_analysis', 'pos_simulation',
                     'pos_realtime')
ROS_MODULES = {
    'pos_common.events', 'pos_common.lockstep', 'pos_common.node_main', 'pos_common.params',
    'pos_common.publishing', 'pos_common.rcl_error', 'pos_common.sample_messages',
    'pos_common.topics',
    'pos_recording.expansion',
    'pos_recording.ros_interfaces',
    'pos_experiment.monitor', 'pos_experiment.orchestrator', 'pos_experiment.report',
    'pos_experiment.rerun', 'pos_experiment.run_experiment',
    'pos_live.export', 'pos_live.playback',
}
"""Modules besides the ``*_node`` ones that may use ROS (plumbing and orchestration)."""


def source_packages(src: Path) -> List[str]:
    """The colcon packages in ``src`` (each directory with a ``package.xml``), sorted."""
    return sorted(p.name for p in src.iterdir() if (p / 'package.xml').is_file())


def unlisted(packages: Iterable[str], layers: Dict[str, int]) -> List[str]:
    """The packages that have no layer in ``layers``, sorted."""
    return sorted(set(packages) - set(layers))


def _modules() -> Dict[str, Path]:
    found = {}
    for package in LAYERS:
        for path in sorted((ROOT / 'src' / package / package).glob('*.py')):
            name = package if path.stem == '__init__' else f'{package}.{path.stem}'
            found[name] = path
    return found


MODULES = _modules()


def _imports(path: Path) -> Set[str]:
    """Every module name imported anywhere in the file (function bodies included)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names |= {f'{node.module}.{alias.name}' for alias in node.names}
    return names


IMPORTS = {module: _imports(path) for module, path in MODULES.items()}


def _suite_modules(names: Set[str]) -> Set[str]:
    return {name for name in names if name in MODULES}


def _closure(module: str) -> Set[str]:
    """Every name ``module`` imports, directly or through suite modules."""
    seen, todo, names = set(), [module], set()
    while todo:
        current = todo.pop()
        if current in seen:
            continue
        seen.add(current)
        names |= IMPORTS[current]
        todo += sorted(_suite_modules(IMPORTS[current]) - seen)
    return names


def _is_ros(name: str) -> bool:
    return name.split('.')[0] in ROS


def test_the_source_tree_holds_every_package_of_the_layers():
    assert set(LAYERS) <= set(source_packages(ROOT / 'src'))
    assert all(any(m.startswith(package) for m in MODULES) for package in LAYERS
               if LAYERS[package] > 0)


def test_if_a_package_in_src_has_no_layer_then_the_layer_test_fails():
    missing = unlisted(source_packages(ROOT / 'src'), LAYERS)
    assert not missing, (f'src/ holds {missing}, which test/test_layers.py does not place: '
                         'give each its layer in LAYERS (and docs/architecture.md)')


def test_if_a_new_package_appears_in_src_then_it_is_reported_unlisted(tmp_path):
    for name in ('pos_common', 'pos_new', 'notes'):
        (tmp_path / name).mkdir()
    for name in ('pos_common', 'pos_new'):
        (tmp_path / name / 'package.xml').write_text('<package format="3"/>')
    (tmp_path / 'README.md').write_text('not a package')
    assert source_packages(tmp_path) == ['pos_common', 'pos_new']
    assert unlisted(source_packages(tmp_path), LAYERS) == ['pos_new']
    assert unlisted(source_packages(tmp_path), {**LAYERS, 'pos_new': 3}) == []


@pytest.mark.parametrize('name', LAW_TESTS)
def test_if_a_control_law_is_tested_then_the_orchestrator_is_not_imported(name):
    imported = sorted(n for n in _imports(ROOT / 'test' / name)
                      if n.split('.')[0] == 'pos_experiment')
    assert not imported, f'test/{name} imports {imported}'


@pytest.mark.parametrize('module', sorted(MODULES))
def test_if_a_module_imports_the_suite_then_only_from_below_or_its_own_package(module):
    package = module.split('.')[0]
    for name in sorted(IMPORTS[module]):
        other = name.split('.')[0]
        if other not in LAYERS or other == package:
            continue
        allowed = LAYERS[other] < LAYERS[package] or (package, other) in SIDEWAYS
        assert allowed, (f'{module} imports {name} (layer {LAYERS[other]}, not below '
                         f'{package}, layer {LAYERS[package]})')
        parts = name.split('.')
        assert not (len(parts) > 1 and parts[1].endswith('_node')), \
            f"{module} imports another package's node: {name}"


def test_if_the_controller_or_the_trajectory_is_installed_then_the_simulator_is_not_needed():
    for module in MODULES:
        if module.startswith(('pos_controller', 'pos_trajectory')):
            assert not any(name.startswith('pos_plant_sim') for name in _closure(module)), module


@pytest.mark.parametrize('module', sorted(m for m in MODULES if m.startswith(ROS_FREE_PACKAGES)
                                           and not m.endswith('_node')))
def test_if_a_package_is_ros_free_then_none_of_its_modules_reaches_ros(module):
    reached = sorted(name for name in _closure(module) if _is_ros(name))
    assert not reached, f'{module} reaches {reached}'


@pytest.mark.parametrize('module', sorted(
    m for m in MODULES if not m.endswith('_node') and m not in ROS_MODULES
    and not m.startswith(ROS_FREE_PACKAGES)))
def test_if_a_module_is_a_core_then_it_never_reaches_ros(module):
    reached = sorted(name for name in _closure(module) if _is_ros(name))
    assert not reached, f'{module} is a core module but reaches {reached}'


def test_if_ros_free_code_mirrors_message_constants_then_they_equal_the_generated_ones():
    import pos_pointing_msgs.msg as messages
    from pos_common import message_constants
    for type_name, names in message_constants.MIRRORED.items():
        generated = getattr(messages, type_name)
        for name in names:
            assert getattr(message_constants, name) == getattr(generated, name), \
                f'{type_name}.{name}'
        declared = {n for n in dir(generated) if n.isupper() and not n.startswith('_')
                    and isinstance(getattr(generated, n), int)}
        assert declared == set(names), f'{type_name}: constants not mirrored'


def test_if_the_architecture_picture_is_read_then_it_shows_every_topic_of_the_suite():
    from pos_common.topics import TOPICS
    source = (ROOT / 'docs' / 'architecture.dot').read_text(encoding='utf-8')
    missing = [name for name in TOPICS if f'"{name}\\n' not in source]
    assert not missing, f'docs/architecture.dot lacks {missing}'
    rendered = (ROOT / 'docs' / 'architecture.svg').read_text(encoding='utf-8')
    assert all(f'>{name}</text>' in rendered for name in TOPICS), 'run make docs'

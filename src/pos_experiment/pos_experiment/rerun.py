"""``rerun BAG [--output-dir DIR]``: run an experiment again from its recording alone.

The recording stores, in its MCAP metadata record ``pos_experiment``, the experiment as run
(``experiment.yaml``), every params file as loaded (``params/<role>.yaml``, then
``params/<role>.<i>.yaml`` for further files), the stage-model files the plant and the
controller read (``models/<role>/<parameter>``) and the seed. ``rerun`` writes them into
``<output-dir>/<name>-rerun-<time>.config/``, points the experiment at those copies and runs
it: with the same seed the new recording's decoded values equal the old one's (lockstep in
simulated time is deterministic). Parameters changed live during the run (its
``parameter_change`` events) are given to the new run's controller as ``retune_schedule``,
applied at the same steps, so a retuned run repeats bit for bit too.

Then it compares: the machine the recording names (:mod:`pos_common.machine`) with this
one, and the two recordings step by step (:mod:`pos_analysis.comparison`): "bit for bit",
or, on another kind of machine, "equal up to step k, not comparable after it"; numbers
that differ on the same kind of machine are a failure (exit 1). Otherwise exit status as
for ``run_experiment``.
"""

import argparse
import json
import sys
from datetime import datetime, timezone
from pathlib import Path

import yaml

from pos_analysis.comparison import compare_recordings, rerun_verdict
from pos_analysis.summary import recorded_parameter_changes
from pos_common.machine import machine_fingerprint
from pos_common.live_changes import parse_change_text, schedule_entry
from pos_experiment.run_plan import MODEL_RECORD_PREFIX
from pos_recording.bag import BagReader
from pos_common.errors import ConfigError
from pos_recording.errors import BagError
from pos_simulation.experiment import load_experiment

__all__ = ['main', 'extract_configuration']


def extract_configuration(bag, directory: Path, output_dir=None) -> Path:
    """Write the stored experiment and params files into ``directory``; return the
    experiment file, rewritten to use them (and ``output_dir`` if given)."""
    stored = BagReader(bag).experiment_record
    if not stored or 'experiment.yaml' not in stored:
        raise BagError(f'{bag}: holds no stored experiment configuration (metadata record '
                       "'pos_experiment' with 'experiment.yaml')")
    document = yaml.safe_load(stored['experiment.yaml'])
    section = document['experiment']
    directory.mkdir(parents=True)
    (directory / 'params').mkdir()
    for role, node in section['nodes'].items():
        files = sorted((key for key in stored if key.startswith(f'params/{role}.')
                        and key.endswith('.yaml')), key=lambda k: (k.count('.'), k))
        paths = []
        for key in files:
            path = directory / key
            path.write_text(stored[key], encoding='utf-8')
            paths.append(str(path))
        if paths:
            node['params_file'] = paths
        else:
            node.pop('params_file', None)
    _point_at_stored_models(stored, section, directory)
    controller = section['nodes'].get('controller')
    if controller is not None:
        # The live changes of the run, at the steps they applied from, replace any schedule
        # the run itself was given (a re-run of a re-run records the same changes again).
        token = stored.get('run_token', '')
        source = '/' + str(controller.get('node_name') or 'controller')   # mapped back
        if section.get('pace') is not None:
            # The real-time mode: the loop node ran the law (pos_realtime.loop_node).
            loop = section['nodes'].get('loop') or {}
            source = '/' + str(loop.get('node_name') or 'loop')
        schedule = []
        for step, node, text in recorded_parameter_changes(
                bag, int(token) if token.isdigit() else None):
            change = parse_change_text(text)
            if node == source and change is not None:
                schedule.append(schedule_entry(step, *change))
        parameters = dict(controller.get('parameters') or {})
        parameters.pop('retune_schedule', None)
        if schedule:
            parameters['retune_schedule'] = schedule
        if parameters:
            controller['parameters'] = parameters
        else:
            controller.pop('parameters', None)
    section['seed'] = int(stored.get('seed', section.get('seed', 0)))
    section['output_dir'] = str(Path(output_dir).resolve()) if output_dir else str(
        Path(bag).resolve().parent.parent.parent)
    experiment = directory / 'experiment.yaml'
    experiment.write_text(yaml.safe_dump(document, sort_keys=False), encoding='utf-8')
    return experiment


def _point_at_stored_models(stored: dict, section: dict, directory: Path) -> None:
    """Write the stage-model files stored with the run into ``directory/models`` and set
    the nodes' parameters to them (the ``model`` key becomes the controller's parameter it
    stood for), so that a re-run reads what the run read even if the files moved."""
    keys = sorted(key for key in stored if key.startswith(MODEL_RECORD_PREFIX))
    if not keys:
        return
    (directory / 'models').mkdir()
    if any(key.startswith(MODEL_RECORD_PREFIX + 'controller/') for key in keys):
        section.pop('model', None)        # it stood for the controller's parameter, now set
    for key in keys:
        role, name = key[len(MODEL_RECORD_PREFIX):].split('/', 1)
        path = directory / 'models' / f'{role}.{name}.yaml'
        path.write_text(stored[key], encoding='utf-8')
        node = section['nodes'].setdefault(role, {})
        node['parameters'] = {**(node.get('parameters') or {}), name: str(path.resolve())}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='rerun', description=__doc__.splitlines()[0])
    parser.add_argument('bag', help='bag directory or .mcap file of the run to repeat')
    parser.add_argument('--output-dir', help='where the new run goes (default: beside the '
                                             'old run directory)')
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    parser.add_argument('--no-plots', action='store_true', help='draw no plots at the end')
    args = parser.parse_args(argv)
    from pos_experiment.orchestrator import Orchestrator, print_result
    stamp = datetime.now(timezone.utc).strftime('%Y%m%d-%H%M%S')
    try:
        bag = Path(args.bag)
        base = Path(args.output_dir) if args.output_dir else bag.resolve().parent.parent
        name = bag.resolve().name if bag.is_dir() else bag.resolve().parent.name
        experiment = extract_configuration(bag, base / f'{name}-rerun-{stamp}.config',
                                           args.output_dir)
        config = load_experiment(experiment)
        orchestrator = Orchestrator(config, progress=None if args.quiet else sys.stderr,
                                    plots=not args.no_plots)
    except (BagError, ConfigError, OSError) as error:
        print(f'rerun: {error}', file=sys.stderr)
        return 2
    result = orchestrator.run()
    print_result(result)
    if result.failure is not None or result.lost:
        print(f'rerun: FAILED: {result.failure or "the recording lost messages"}',
              file=sys.stderr)
        return 1
    recorded = BagReader(bag).experiment_record.get('machine', '')
    try:
        lines, failed = rerun_verdict(json.loads(recorded) if recorded else {},
                                      machine_fingerprint(),
                                      compare_recordings(bag, result.bag_dir))
    except BagError as error:
        print(f'rerun: cannot compare with the recording: {error}', file=sys.stderr)
        return 1
    print('\n'.join(lines))
    if failed:
        print('rerun: FAILED: the numbers differ from the recording\'s', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

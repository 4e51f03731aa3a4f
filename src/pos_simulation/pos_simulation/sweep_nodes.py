"""A sweep's cases through the nodes (``through_nodes: true``, or ``{every: N}`` for cases 0,
N, 2N, ...): each case an experiment run by ``run_experiment`` as a process, its row read
from the recording (ROS-free here).

The ROS-free loop gives the nodes' numbers bit for bit (``test/test_hostile.py``); a spec
that runs cases through the nodes checks that on its own cases, or runs what only the nodes
do. Each case becomes an experiment file of its own in ``DIR/nodes/`` — the base file with
the case's seed and length, and every parameter of the plant, controller and trajectory
given in full (no params file of theirs read) — run one at a time on the host that runs the
sweep, each in a ROS domain of its own (claimed with :mod:`pos_common.domains`, as the test
sessions claim theirs; discovery on this host, as every process the suite starts), and its
metrics are computed from its recording (:func:`pos_analysis.summary.load_run`) as the
ROS-free rows' are from memory. The sweep does not import the orchestrator: it runs its
executable."""

import math
import os
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any, Dict, List, Sequence

import yaml

from pos_analysis.report import recorded_events
from pos_common.domains import DOMAIN_IDS, claim_domain_id
from pos_common.env import child_environment
from pos_analysis.summary import load_run
from pos_simulation.sweep_cases import CaseTask, case_row, metric_value
from pos_simulation.sweep_spec import ROLES

__all__ = ['run_batch_through_nodes', 'experiment_document']

_last_domain = [None]
"""The ROS domain the last case through the nodes in this process ran in."""


def experiment_document(task: CaseTask, name: str, output_dir: Path) -> Dict[str, Any]:
    """The experiment file of one case: the base file's, with the case's seed and length and
    every node parameter given in full."""
    document = yaml.safe_load(task.template.source_text)
    section = document['experiment']
    config = task.config()
    section.update({'name': name, 'seed': config.seed, 'duration_s': config.duration_s,
                    'output_dir': str(output_dir),
                    'report_window_s': list(config.report_window_s)})
    for role, entry in section['nodes'].items():
        node = config.nodes[role]
        if role in ROLES:
            entry.pop('params_file', None)
            entry['parameters'] = dict(node.parameters)
        else:
            entry['params_file'] = [str(path) for path in node.params_files]
    return document


def _run_one(task: CaseTask, directory: Path, executable: str) -> Dict[str, Any]:
    begin = time.perf_counter()
    row = case_row(task)
    name = f'case{task.index:07d}'
    case_dir = directory / name
    shutil.rmtree(case_dir, ignore_errors=True)
    case_dir.mkdir(parents=True)
    path = case_dir / f'{name}.yaml'
    path.write_text(yaml.safe_dump(experiment_document(task, name, case_dir / 'runs'),
                                   sort_keys=False))
    # A domain of the case's own, held while it runs: never the sweep's own (given or
    # claimed), a test session's or another sweep's (pos_common.domains); the cases take
    # them in turn, so a node the case before left behind is not in the next one's.
    last = _last_domain[0]
    ids = [i for i in DOMAIN_IDS if str(i) != os.environ.get('ROS_DOMAIN_ID') and i != last]
    try:
        domain, claim = claim_domain_id(ids=ids, start=next(
            (n for n, i in enumerate(ids) if last is not None and i > last), 0))
        _last_domain[0] = domain
    except RuntimeError as error:
        row.update({'status': 'failed', 'error': str(error),
                    'wall_s': time.perf_counter() - begin})
        row.update({metric: math.nan for metric, *_ in task.metrics})
        return row
    try:
        done = subprocess.run([executable, str(path), '--quiet', '--no-plots'],
                              env=child_environment(ROS_DOMAIN_ID=str(domain)),
                              capture_output=True, text=True)
    finally:
        claim.close()
    lines = [line for line in done.stderr.splitlines() if line.startswith('run_experiment:')]
    bags = sorted(path.parent for path in (case_dir / 'runs').rglob('metadata.yaml'))
    if not bags:
        row['status'] = 'failed'
        row['error'] = (lines[-1] if lines else f'run_experiment exited {done.returncode} '
                        'and left no recording')
    else:
        codes = [event.split(':', 1)[0] for event in recorded_events(bags[-1])]
        row['model_switches'] = codes.count('model_switch')
        row['fallbacks'] = codes.count('estimator_fallback')
        row['events'] = ','.join(codes)
        if any('stopped safely' in line or 'SAFETY STOP' in line for line in lines):
            row['status'], row['error'] = 'stopped_safely', lines[-1]
        elif done.returncode != 0:
            row['status'] = 'failed'
            row['error'] = lines[-1] if lines else f'run_experiment exited {done.returncode}'
        else:
            data = load_run(bags[-1])
            for metric, of, axis, window in task.metrics:
                row[metric] = metric_value(data, of, axis, window)
    row['wall_s'] = time.perf_counter() - begin
    if row['status'] != 'ok':
        row.update({metric: math.nan for metric, *_ in task.metrics})
    return row


def run_batch_through_nodes(tasks: Sequence[CaseTask], directory: Path,
                            executable: str = 'run_experiment') -> List[Dict[str, Any]]:
    """The rows of ``tasks`` run through the nodes one after the other (``directory``: where
    their experiment files and recordings go)."""
    return [_run_one(task, Path(directory), executable) for task in tasks]

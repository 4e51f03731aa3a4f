"""The shipped experiments' figures, ROS-free, and what a change did to them.

    python tools/experiment_figures.py                # each figure of config/experiments/
    python tools/experiment_figures.py --base COMMIT  # the same for COMMIT, built beside this
                                                      # tree, compared figure by figure

Each experiment runs on the compiled ROS-free loop (the nodes' arithmetic bit for bit,
``test/test_hostile.py``) with the metrics its file asks for; every number of its summary
is printed as ``<experiment>.<figure>=<value>`` with all its digits. ``--base`` builds
COMMIT beside this tree (tools/base_tree.py: ``git archive`` into a temporary directory,
colcon against this venv), runs that commit's own copy of this script there (its experiment
files, its code, whatever its modules are called), and prints each figure that differs, by
how much, and a last line with the count and the largest relative change. "Unchanged" is
thereby checked against a commit on the same machine, never against numbers stored from
another one. ``make numbers`` and ``make numbers BASE=<commit>`` call this.
"""

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tools'))

from base_tree import build_base, run_in_base  # noqa: E402
_LEFT_OUT = ('bag', 'topic_counts', 'wall_time_s', 'real_time_factor', 'processes', 'notes',
             'foreign_messages', 'rejected_inputs', 'parameter_changes')


def _flatten(value, prefix: str, out: dict) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _flatten(item, f'{prefix}.{key}' if prefix else str(key), out)
    elif isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            _flatten(item, f'{prefix}.{index}', out)
    elif isinstance(value, bool):
        out[prefix] = float(value)
    elif isinstance(value, (int, float)):
        out[prefix] = float(value)


def experiment_figures(root: Path, progress=print) -> dict:
    """{"<experiment>.<figure>": value} of every experiment file under ``root``."""
    from pos_analysis.summary import summarize
    from pos_simulation.experiment import load_experiment
    from pos_simulation.simulation import simulate_experiment
    figures = {}
    for path in sorted((root / 'config' / 'experiments').glob('*.yaml')):
        start = time.perf_counter()
        config = load_experiment(path)
        data, _ = simulate_experiment(config)
        summary = summarize(data, config.report_window_s, config.metrics).as_dict()
        flat = {}
        for key in _LEFT_OUT:
            summary.pop(key, None)
        _flatten(summary, '', flat)
        figures.update({f'{config.name}.{key}': value for key, value in flat.items()})
        progress(f'# {config.name}: {len(flat)} figures ({time.perf_counter() - start:.1f} s)')
    return figures


def _relative(base: float, now: float) -> float:
    if base == now or (math.isnan(base) and math.isnan(now)):
        return 0.0
    scale = max(abs(base), abs(now))
    return math.inf if scale == 0 or not math.isfinite(scale) else abs(now - base) / scale


def compare(base: dict, now: dict) -> list:
    """Lines: each figure that differs (or exists on one side only), then the count."""
    lines, largest, changed = [], 0.0, 0
    for name in sorted(set(base) | set(now)):
        if name not in base or name not in now:
            side = 'only now' if name in now else 'only in base'
            lines.append(f'{name}: {side} ({now.get(name, base.get(name))!r})')
            changed += 1
            continue
        relative = _relative(base[name], now[name])
        if relative:
            changed += 1
            largest = max(largest, relative)
            lines.append(f'{name}: {base[name]!r} -> {now[name]!r} '
                         f'(diff {now[name] - base[name]:+.3e}, relative {relative:.2e})')
    lines.append(f'compared {len(set(base) | set(now))} figures: {changed} changed, '
                 f'largest relative change {largest:.2e}')
    return lines


def _figures_of(directory: Path, output: Path) -> dict:
    """Run the base's own copy of this script in the built tree ``directory``; its figures."""
    run_in_base(directory, [sys.executable, str(directory / 'tools' / Path(__file__).name),
                            '--json', str(output)])
    return json.loads(output.read_text())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--base', help='a commit to compare with, built beside this tree')
    parser.add_argument('--json', type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.json is not None:       # the child of --base: figures of the current directory
        args.json.write_text(json.dumps(experiment_figures(Path.cwd())))
        return 0
    if args.base is None:
        for name, value in experiment_figures(ROOT).items():
            print(f'{name}={value!r}')
        return 0
    with tempfile.TemporaryDirectory(prefix='pos-numbers-') as temporary:
        base_tree = Path(temporary) / 'base'
        base_tree.mkdir()
        build_base(args.base, base_tree, 'numbers')
        print(f'# figures of {args.base}', flush=True)
        base = _figures_of(base_tree, Path(temporary) / 'base.json')
    print('# figures of the work tree', flush=True)
    now = experiment_figures(ROOT)
    print('\n'.join(compare(base, now)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

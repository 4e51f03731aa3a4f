"""``make soak``: a long run through the nodes, to show that nothing grows with its length.

Runs the MVSTC circle for 60 s simulated (600,000 steps at 10 kHz) through the separate
nodes, recorder on, and prints ``name=value`` lines: the peak resident memory (VmHWM) of
every process at 10 %, 50 % and 100 % of the run (read from /proc while it runs; the
orchestrator's also after it has analysed the recording, which holds every step in memory),
the messages lost (0), the wall time and the run's numbers. Not part of ``make test``.
``--duration-s`` runs another length.
"""

import argparse
import re
import resource
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MILESTONES = (0.1, 0.5, 1.0)


def _peak_rss_bytes(pid: int) -> int:
    """VmHWM of a running process [bytes] (0 if it is gone)."""
    try:
        text = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return 0
    match = re.search(r'^VmHWM:\s+(\d+) kB', text, re.MULTILINE)
    return int(match.group(1)) * 1024 if match else 0


class Milestones:
    """The orchestrator's progress stream: passes the lines on, and at each milestone
    samples the peak memory of the orchestrator and of every node process."""

    def __init__(self, orchestrator_ref, stream):
        self.orchestrator_ref = orchestrator_ref
        self.stream = stream
        self.samples = {}          # fraction -> {process: peak RSS [bytes]}

    def write(self, text: str) -> None:
        self.stream.write(text)
        match = re.search(r'step (\d+)/(\d+)', text)
        if match is None:
            return
        fraction = int(match.group(1)) / int(match.group(2))
        for milestone in MILESTONES:
            if fraction >= milestone and milestone not in self.samples:
                sample = {process.role: _peak_rss_bytes(process.pid)
                          for process in self.orchestrator_ref[0].processes}
                sample['orchestrator'] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
                self.samples[milestone] = sample

    def flush(self) -> None:
        self.stream.flush()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='soak', description=__doc__.splitlines()[0])
    parser.add_argument('--duration-s', type=float, default=60.0,
                        help='simulated duration [s] (default 60)')
    parser.add_argument('--experiment', default=str(ROOT / 'config/experiments/'
                                                    'circle_mvstc.yaml'))
    parser.add_argument('--output-dir', default=str(ROOT / 'runs' / 'soak'))
    args = parser.parse_args(argv)
    from pos_simulation.experiment import load_experiment
    from pos_experiment.orchestrator import Orchestrator, print_result
    config = load_experiment(args.experiment, {'duration_s': args.duration_s,
                                               'report_window_s': [1.0, args.duration_s],
                                               'output_dir': args.output_dir})
    holder = [None]
    milestones = Milestones(holder, sys.stderr)
    orchestrator = holder[0] = Orchestrator(config, progress=milestones)
    result = orchestrator.run()
    print_result(result)
    if result.failure is not None or result.summary is None:
        print(f'soak: FAILED: {result.failure}', file=sys.stderr)
        return 1
    analysed = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    lines = [f'soak_steps={result.summary.steps}',
             f'soak_simulated_s={result.summary.steps * config.sample_period_s:g}',
             f'soak_wall_s={result.wall_time_s:.1f}',
             f'soak_messages_lost_topics={len(result.lost)}',
             f'soak_foreign_messages={sum(result.summary.foreign.values())}']
    for axis, stats in result.summary.errors.items():
        lines.append(f'soak_max_error_{axis}_urad={stats.max_abs_urad:.3f}')
        lines.append(f'soak_rms_error_{axis}_urad={stats.rms_urad:.3f}')
    processes = sorted({p for sample in milestones.samples.values() for p in sample})
    for process in processes:
        for milestone in MILESTONES:
            value = milestones.samples.get(milestone, {}).get(process)
            if value is not None:
                lines.append(f'soak_peak_rss_mib_{process}_{round(100 * milestone)}pct='
                             f'{value / 2**20:.1f}')
    lines.append(f'soak_peak_rss_mib_orchestrator_after_analysis={analysed / 2**20:.1f}')
    print('\n'.join(lines))
    print('\n| process | peak RSS at 10 % | at 50 % | at 100 % |\n| --- | --- | --- | --- |')
    for process in processes:
        cells = [milestones.samples.get(m, {}).get(process) for m in MILESTONES]
        print(f'| {process} | ' + ' | '.join('-' if c is None else f'{c / 2**20:.1f} MiB'
                                              for c in cells) + ' |')
    return 1 if result.lost else 0


if __name__ == '__main__':
    raise SystemExit(main())

"""``make soak``: long runs through the nodes, to show that nothing grows with their length.

1. The MVSTC circle for 60 s simulated (600,000 steps at 10 kHz) in lockstep through the
   separate nodes, recorder on;
2. the same circle in the real-time mode (``config/experiments/circle_mvstc_realtime.yaml``:
   the loop node at 10 kHz on the wall clock) for 60 s, then for 10 minutes (6,000,000
   steps), after 20 s of the empty paced loop (the machine's own deadline limit under its
   present load, which issue 26's deadline goals are relative to).

For each run it prints ``name=value`` lines: the peak resident memory (VmHWM) of every
process at 10 %, 50 % and 100 % of the run (read from /proc while it runs; the
orchestrator's also after it has analysed the recording), the messages lost (0), the wall
time, the run's numbers, the deadline statistics of the real-time runs against the goals;
then the recording analysed again by ``summarize --plots`` in a process of its own, whose
peak RSS (``getrusage`` of the child) is the streaming analysis' memory: the 10-minute
run's must be within 10 % of the 60 s run's. Exit status 1 if a run fails, loses a message
or misses that. Not part of ``make test``.

    python tools/soak.py [--only lockstep|realtime] [--realtime-duration-s 600]
    python tools/soak.py --analyse BAG [BAG ...]     # the analysis' memory alone
"""

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MILESTONES = (0.1, 0.5, 1.0)
MEMORY_TOLERANCE = 0.10
"""The 10-minute run's analysis may use at most this much more memory than the 60 s run's."""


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


def analysis_peak_rss_bytes(bag: Path) -> tuple:
    """(peak RSS [bytes], wall time [s]) of ``summarize BAG --plots`` in a process of its
    own (the streaming analysis alone, plots included): its VmHWM, which it prints itself
    as it ends (``--child-analysis``; a child's ``ru_maxrss`` would count the parent's
    memory it was forked from).

    Raises
    ------
    RuntimeError
        ``summarize`` failed (its last error line).
    """
    with tempfile.TemporaryDirectory(prefix='soak-plots-') as plots:
        begin = time.monotonic()
        child = subprocess.run([sys.executable, str(Path(__file__).resolve()),
                                '--child-analysis', str(bag), plots],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wall = time.monotonic() - begin
    match = re.search(r'^child_peak_rss_bytes=(\d+)$', child.stdout, re.MULTILINE)
    if child.returncode != 0 or match is None:
        lines = [line for line in child.stderr.splitlines() if line.strip()]
        raise RuntimeError(f'summarize {bag}: exit {child.returncode}: '
                           f'{lines[-1] if lines else ""}')
    return int(match.group(1)), wall


def _child_analysis(bag: str, plots: str) -> int:
    """``summarize BAG --plots DIR``, then this process's VmHWM [bytes] on stdout."""
    from pos_analysis.summarize import main as summarize
    status = summarize([bag, '--plots', plots])
    print(f'child_peak_rss_bytes={_peak_rss_bytes(os.getpid())}')
    return status


def _empty_loop(periods: int):
    """The empty paced loop's deadline statistics over ``periods`` periods of 100 µs (the
    wait and the stamps only), as ``tools/bench_realtime.py`` measures it."""
    import numpy as np
    from pos_analysis.deadline import deadline_stats
    from pos_realtime.clock import DEFAULT_SPIN_NS, monotonic_ns, set_timer_slack_ns
    from pos_realtime.loop import new_timing, paced_empty
    set_timer_slack_ns(1)
    lateness = np.zeros(periods, dtype=np.int64)
    io_latency = np.zeros(periods, dtype=np.int64)
    missed = np.zeros(periods, dtype=bool)
    timing = new_timing(monotonic_ns() + 1_000_000, 100_000, DEFAULT_SPIN_NS)
    for start in range(0, periods, 10_000):
        paced_empty(start, min(start + 10_000, periods), timing, lateness, io_latency, missed)
    return deadline_stats(lateness, missed, io_latency)


def soak_run(label: str, experiment: str, duration_s: float, output_dir: str):
    """Run ``experiment`` for ``duration_s`` [s] simulated; (name=value lines, result,
    milestone samples)."""
    from pos_simulation.experiment import load_experiment
    from pos_experiment.orchestrator import Orchestrator, print_result
    config = load_experiment(experiment, {'duration_s': duration_s,
                                          'report_window_s': [1.0, duration_s],
                                          'output_dir': output_dir})
    holder = [None]
    milestones = Milestones(holder, sys.stderr)
    orchestrator = holder[0] = Orchestrator(config, progress=milestones)
    result = orchestrator.run()
    print_result(result)
    analysed = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    name = f'soak_{label}'
    if result.summary is None:
        return [f'{name}_failed=1'], result
    summary = result.summary
    lines = [f'{name}_steps={summary.steps}',
             f'{name}_simulated_s={summary.steps * config.sample_period_s:g}',
             f'{name}_wall_s={result.wall_time_s:.1f}',
             f'{name}_messages_lost_topics={len(result.lost)}',
             f'{name}_foreign_messages={sum(summary.foreign.values())}']
    for axis, stats in summary.errors.items():
        lines.append(f'{name}_max_error_{axis}_urad={stats.max_abs_urad:.3f}')
        lines.append(f'{name}_rms_error_{axis}_urad={stats.rms_urad:.3f}')
    if summary.deadline is not None:
        d = summary.deadline
        lines += [f'{name}_p50_late_us={d.p50_late_us:.2f}',
                  f'{name}_p999_late_us={d.p999_late_us:.1f}',
                  f'{name}_max_late_us={d.max_late_us:.1f}',
                  f'{name}_missed_ppm={d.missed_ppm:.0f}',
                  f'{name}_longest_missed_run={d.longest_missed_run}']
        if d.p50_io_us is not None:
            lines += [f'{name}_p50_io_us={d.p50_io_us:.2f}',
                      f'{name}_p999_io_us={d.p999_io_us:.1f}']
    if result.safety_stop:
        lines.append(f'{name}_safety_stop="{result.safety_stop}"')
    processes = sorted({p for sample in milestones.samples.values() for p in sample})
    for process in processes:
        for milestone in MILESTONES:
            value = milestones.samples.get(milestone, {}).get(process)
            if value is not None:
                lines.append(f'{name}_peak_rss_mib_{process}_{round(100 * milestone)}pct='
                             f'{value / 2**20:.1f}')
    lines.append(f'{name}_peak_rss_mib_orchestrator_after_analysis={analysed / 2**20:.1f}')
    table = ['', f'{label}: | process | peak RSS at 10 % | at 50 % | at 100 % |',
             '| --- | --- | --- | --- |']
    for process in processes:
        cells = [milestones.samples.get(m, {}).get(process) for m in MILESTONES]
        table.append(f'| {process} | ' + ' | '.join('-' if c is None else f'{c / 2**20:.1f} MiB'
                                                   for c in cells) + ' |')
    print('\n'.join(table), file=sys.stderr)
    return lines, result


def _ok(result) -> bool:
    return result.summary is not None and result.failure is None and not result.lost


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='soak', description=__doc__.splitlines()[0])
    parser.add_argument('--duration-s', type=float, default=60.0,
                        help='simulated duration of the lockstep run and of the short '
                             'real-time run [s] (default 60)')
    parser.add_argument('--realtime-duration-s', type=float, default=600.0,
                        help='the long real-time run [s] (default 600: 6,000,000 steps)')
    parser.add_argument('--only', choices=('lockstep', 'realtime'),
                        help='run only the lockstep soak or only the real-time runs')
    parser.add_argument('--experiment', default=str(ROOT / 'config/experiments/'
                                                    'circle_mvstc.yaml'))
    parser.add_argument('--realtime-experiment', default=str(
        ROOT / 'config/experiments/circle_mvstc_realtime.yaml'))
    parser.add_argument('--empty-loop-periods', type=int, default=200_000,
                        help='periods of the empty loop before the long run (0: none)')
    parser.add_argument('--output-dir', default=str(ROOT / 'runs' / 'soak'))
    parser.add_argument('--analyse', nargs='+', metavar='BAG',
                        help='only measure the streaming analysis of these recordings')
    parser.add_argument('--child-analysis', nargs=2, metavar=('BAG', 'PLOTS'),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child_analysis:
        return _child_analysis(*args.child_analysis)
    if args.analyse:
        for bag in args.analyse:
            peak, wall = analysis_peak_rss_bytes(Path(bag))
            print(f'soak_analysis_peak_rss_mib={peak / 2**20:.1f} soak_analysis_wall_s='
                  f'{wall:.1f} bag={bag}', flush=True)
        return 0
    lines, status = [], 0
    if args.only != 'realtime':
        more, result = soak_run('lockstep', args.experiment, args.duration_s, args.output_dir)
        lines += more
        status |= not _ok(result)
    if args.only != 'lockstep':
        short, result = soak_run('realtime_short', args.realtime_experiment, args.duration_s,
                                 args.output_dir)
        lines += short
        status |= not _ok(result)
        short_bag = result.bag_dir if _ok(result) else None
        empty = None
        if args.empty_loop_periods:
            empty = _empty_loop(args.empty_loop_periods)
            lines += [f'soak_empty_loop_p999_late_us={empty.p999_late_us:.1f}',
                      f'soak_empty_loop_missed_ppm={empty.missed_ppm:.0f}']
        long_lines, result = soak_run('realtime_long', args.realtime_experiment,
                                      args.realtime_duration_s, args.output_dir)
        lines += long_lines
        status |= not _ok(result)
        deadline = result.summary.deadline if result.summary is not None else None
        if empty is not None and deadline is not None:
            missed_goal = deadline.missed_ppm <= empty.missed_ppm + 100
            lateness_goal = deadline.p999_late_us <= 2 * empty.p999_late_us + 10
            lines += [f'soak_goal_missed_ppm_held={int(missed_goal)}',
                      f'soak_goal_p999_late_held={int(lateness_goal)}']
        if short_bag is not None and _ok(result):
            peaks = []
            for label, bag in (('realtime_short', short_bag),
                               ('realtime_long', result.bag_dir)):
                peak, wall = analysis_peak_rss_bytes(bag)
                peaks.append(peak)
                lines += [f'soak_{label}_analysis_peak_rss_mib={peak / 2**20:.1f}',
                          f'soak_{label}_analysis_wall_s={wall:.1f}']
            ratio = peaks[1] / peaks[0]
            lines.append(f'soak_analysis_memory_ratio_long_to_short={ratio:.3f}')
            if ratio > 1 + MEMORY_TOLERANCE:
                print(f'soak: the long run\'s analysis took {ratio:.3f} x the short run\'s '
                      f'memory: allowed {1 + MEMORY_TOLERANCE:.2f}', file=sys.stderr)
                status = 1
    print('\n'.join(lines))
    return int(bool(status))


if __name__ == '__main__':
    raise SystemExit(main())

"""``make bench``: the suite's speed, measured in one run on this machine.

Prints one ``name=value`` line per figure as it is measured, then a table, which it also
writes into ``docs/performance.md`` between the ``<!-- bench:begin -->`` and
``<!-- bench:end -->`` markers (with the date, the commit and the machine), so the page
cannot drift from what was measured. Every figure comes from this run: the transport limit
(a ping-pong of the suite's messages), the lockstep loop through the separate nodes with the
recorder on (the 4 s circle with PID and MVSTC; 0.5 s, 4 s and 20 s MVSTC runs for how cost
grows), each node's CPU time per step and peak memory (from the nodes' own FINISHED
statuses), the recorder's lossless throughput, the ROS-free loop's real-time factor, and the
bag writers on the recorder's real load; then the headline figures of the benches with
make targets of their own (:data:`SUB_BENCHES`: the live bridge's cost, the real-time loop's
deadlines with and without the bridge and the remote stage, the sweep's speed-up), each run
as a process of its own. Nothing is asserted: docs/performance.md says what the figures mean.

    make bench                      # everything (several minutes), and the page
    make bench BASE=<commit>        # and the core factors against that commit, paired
    python tools/bench.py --quick   # fewer and shorter runs, printed only
    python tools/bench.py --no-page # everything, printed only

With ``--base COMMIT`` (``make bench BASE=<commit>``), COMMIT is built beside the tree
(tools/base_tree.py, as ``make numbers BASE=`` does) and the ROS-free core real-time factors
of COMMIT and of the work tree are measured in alternating paired rounds, each tree's own
tools/bench_core.py in a process of its own tree (tools/bench_core.py
``core_factors_vs_base``): ``core_rt_factor_<law>_vs_base`` is the median of the rounds'
ratios (work tree / base), printed next to the absolute factors.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tools'))

from pos_common import doc_markers  # noqa: E402
from pos_common.env import child_environment  # noqa: E402

FIGURES = {}
TABLE = []
PAGE = ROOT / 'docs' / 'performance.md'
BEGIN_MARKER = '<!-- bench:begin -->'
END_MARKER = '<!-- bench:end -->'


def replace_between_markers(text: str, content: str, begin: str = BEGIN_MARKER,
                            end: str = END_MARKER, where: str = 'the page') -> str:
    """:func:`pos_common.doc_markers.replace_between_markers` with the bench's markers."""
    return doc_markers.replace_between_markers(text, content, begin, end, where)


def _commit() -> str:
    """The short commit id of the checkout, and whether tracked files differ from it."""
    def git(*args):
        return subprocess.run(['git', '-C', str(ROOT), *args], capture_output=True,
                              text=True, timeout=30)
    head = git('rev-parse', '--short', 'HEAD')
    if head.returncode != 0:
        return 'an unknown commit'
    dirty = git('status', '--porcelain', '--untracked-files=no').stdout.strip()
    return head.stdout.strip() + (' with uncommitted changes' if dirty else '')


def table_markdown(machine: str, took_s: float) -> str:
    """The page's block: when, on what and at which commit, then the table of figures."""
    when = datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    lines = [f'Measured by `make bench` on {when} at {_commit()} ({machine}); the bench took '
             f'{took_s / 60:.0f} min.', '',
             '| figure | value | unit | goal / note |', '| --- | --- | --- | --- |']
    lines += [f'| `{name}` | {text} | {unit} | {goal} |' for name, text, unit, goal in TABLE]
    return '\n'.join(lines) + '\n'


def write_page(page: Path, block: str) -> None:
    """Put ``block`` between the bench markers of ``page``; the rest of the page is kept.
    The new text goes to a temporary file first, so a failure leaves the page as it was."""
    text = replace_between_markers(page.read_text(encoding='utf-8'), block, where=str(page))
    temporary = page.with_name(page.name + '.tmp')
    temporary.write_text(text, encoding='utf-8')
    temporary.replace(page)


def figure(name: str, value, unit: str = '', goal: str = '') -> None:
    """Print ``name=value`` now and keep it for the table."""
    FIGURES[name] = value
    text = f'{value:.4g}' if isinstance(value, float) else str(value)
    print(f'{name}={text}', flush=True)
    TABLE.append((name, text, unit, goal))


def _environment() -> dict:
    # The benchmark's own DDS domain, so that nothing else on the host disturbs it.
    return child_environment(ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID') or '73')


def pingpong(count: int, serialized: bool, repeats: int = 3) -> float:
    """Round trips per second of the ping-pong (tools/bench_pingpong.py): the best of
    ``repeats`` runs, since the limit is what the transport can do when nothing else runs."""
    return max(_pingpong_once(count, serialized) for _ in range(repeats))


def _pingpong_once(count: int, serialized: bool) -> float:
    script = str(ROOT / 'tools' / 'bench_pingpong.py')
    kind = ['serialized', 'events'] if serialized else ['objects', 'single_threaded']
    env = _environment()
    pong = subprocess.Popen([sys.executable, script, 'pong', str(count), *kind], env=env,
                            stdout=subprocess.DEVNULL)
    try:
        ping = subprocess.run([sys.executable, script, 'ping', str(count), *kind], env=env,
                              capture_output=True, text=True, timeout=300)
    finally:
        try:
            pong.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pong.kill()
            pong.wait()
    if ping.returncode != 0:
        raise RuntimeError(f'ping-pong failed: {ping.stderr.strip()}')
    return float(ping.stdout.strip().split('=')[1])


def lockstep(experiment: str, duration_s: float, runs: Path, tag: str = '',
             watcher=None) -> dict:
    """Run an experiment through the separate nodes (run_experiment), return its summary.

    ``watcher(output_dir, process)``, if given, is called once the orchestrator runs and
    returns a function called after it ended (a client of the run's live bridge)."""
    executable = ROOT / 'install' / 'pos_experiment' / 'lib' / 'pos_experiment' / \
        'run_experiment'
    output = runs / f'{Path(experiment).stem}-{duration_s:g}s{tag}'
    process = subprocess.Popen(
        [str(executable), '--quiet', '--duration-s', str(duration_s), '--output-dir',
         str(output), str(ROOT / experiment)], env=_environment(), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    finish = watcher(output, process) if watcher is not None else None
    try:
        _, stderr = process.communicate(timeout=3600)
    finally:
        if finish is not None:
            finish()
    if process.returncode != 0:
        raise RuntimeError(f'{experiment}: {stderr.strip()}')
    summary = yaml.safe_load(next(output.glob('*/summary.yaml')).read_text())
    summary['complete'] = any(n.startswith('complete') for n in summary['notes'])
    return summary


def paired_lockstep(law: str, experiment: str, rounds: int, round_trips: int,
                    runs: Path) -> dict:
    """``rounds`` times: the ping-pong, then the 4 s circle through the nodes, back to back.

    The ratio of a round divides its steps/s by the ping-pong measured just before it: this
    VM's speed drifts by tens of per cent (the same ping-pong, unchanged code: 2 700 to
    4 000 round trips/s), so a ratio of two figures measured minutes apart says more about
    the drift than about the loop. The figures are the round with the
    median ratio, and the lowest and highest ratio; returns that round's summary."""
    paired = []
    for index in range(rounds):
        limit = pingpong(round_trips, serialized=False)
        summary = lockstep(experiment, 4.0, runs, tag=f'-{law}-{index}')
        rate = summary['steps'] / summary['processes']['plant']['wall_time_s']
        print(f'  round {index + 1}/{rounds} {law}: ping-pong {limit:.0f} round trips/s, '
              f'lockstep {rate:.0f} steps/s, ratio {rate / limit:.3f}', flush=True)
        paired.append((rate / limit, rate, limit, summary))
    paired.sort(key=lambda entry: entry[0])
    ratio, rate, limit, summary = paired[len(paired) // 2]
    figure(f'lockstep_steps_per_s_{law}', rate, 'steps/s', 'the median round')
    figure(f'lockstep_pingpong_round_trips_per_s_{law}', limit, 'round trips/s',
           "that round's ping-pong")
    figure(f'lockstep_ratio_{law}', ratio, '', f'>= 0.8 (median of {rounds} rounds)')
    figure(f'lockstep_ratio_{law}_min', paired[0][0], '', 'the lowest round')
    figure(f'lockstep_ratio_{law}_max', paired[-1][0], '', 'the highest round')
    figure(f'lockstep_complete_{law}', int(all(entry[3]['complete'] for entry in paired)),
           '1 = every round lossless')
    steps = summary['steps']
    for name, usage in summary['processes'].items():
        figure(f'cpu_us_per_step_{name}_{law}', 1e6 * usage['cpu_time_s'] / steps, 'µs')
    recorded = sum(summary['topic_counts'].values())
    figure(f'recorder_load_msgs_per_s_{law}', recorded / summary['processes']['plant'][
        'wall_time_s'], 'msgs/s')
    return summary


def recorder_throughput(count: int) -> float:
    """Messages per second the recorder takes losslessly (tools/bench_recorder.py)."""
    result = subprocess.run([sys.executable, str(ROOT / 'tools' / 'bench_recorder.py'),
                             str(count)], env=_environment(), capture_output=True, text=True,
                            timeout=600)
    if result.returncode != 0:
        raise RuntimeError(f'recorder benchmark failed: {result.stderr.strip()}')
    return float(result.stdout.strip().split('=')[1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='bench', description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true',
                        help='fewer and shorter runs (printed only, not written to the page)')
    parser.add_argument('--no-page', action='store_true',
                        help=f'print the table only; do not write it into {PAGE.name}')
    parser.add_argument('--base', metavar='COMMIT',
                        help='also compare the core factors with COMMIT, built beside the tree')
    args = parser.parse_args(argv)
    started = time.monotonic()
    write = not (args.quick or args.no_page)
    if write:   # before minutes of measuring: a page without its markers fails now
        try:
            replace_between_markers(PAGE.read_text(encoding='utf-8'), '', where=str(PAGE))
        except (OSError, ValueError) as error:
            print(f'bench: {error} (or run with --no-page)', file=sys.stderr)
            return 2
    with tempfile.TemporaryDirectory(prefix='pos-bench-base-') as base_directory:
        base_tree = None
        if args.base is not None:     # first: a bad commit or a failed build stops it now
            from base_tree import build_base
            base_tree = Path(base_directory) / 'base'
            base_tree.mkdir()
            build_base(args.base, base_tree, 'bench')
        _measure(args, base_tree)
    took_s = time.monotonic() - started
    block = table_markdown(MACHINE, took_s)
    print()
    print(block, end='')
    if write:
        write_page(PAGE, block)
        print(f'\nwritten into {PAGE.relative_to(ROOT)}', flush=True)
    print(f'\nbench took {took_s:.0f} s', file=sys.stderr)
    return 0


MACHINE = (f'{os.cpu_count()} cores, {os.uname().machine}, Python '
           f'{sys.version.split()[0]}')


def _measure(args, base_tree) -> None:
    """Every figure of the bench; the core factors against ``base_tree`` if one is given."""
    round_trips = 5000 if args.quick else 20000
    print(f'machine: {MACHINE}', flush=True)
    limit = pingpong(round_trips, serialized=False)
    figure('pingpong_round_trips_per_s', limit, 'round trips/s',
           'objects, SingleThreadedExecutor each')
    figure('pingpong_round_trips_per_s_serialized', pingpong(round_trips, serialized=True),
           'round trips/s', "the nodes' path: CDR bytes, EventsExecutor")
    rounds = 1 if args.quick else 3
    with tempfile.TemporaryDirectory() as directory:
        runs = Path(directory)
        pid = paired_lockstep('pid', 'config/experiments/circle_pid.yaml', rounds,
                              round_trips, runs)
        mvstc = paired_lockstep('mvstc', 'config/experiments/circle_mvstc.yaml', rounds,
                                round_trips, runs)
        figure('make_run_wall_s', pid['wall_time_s'], 's', 'the PID circle, whole run')
        for duration in ((0.5, 20.0) if not args.quick else (0.5,)):
            summary = lockstep('config/experiments/circle_mvstc.yaml', duration, runs)
            steps_per_s = summary['steps'] / summary['processes']['plant']['wall_time_s']
            figure(f'lockstep_steps_per_s_mvstc_{duration:g}s', steps_per_s, 'steps/s',
                   'flat')
            for name, usage in summary['processes'].items():
                figure(f'peak_rss_mib_{name}_{duration:g}s', usage['peak_rss_bytes'] / 2**20,
                       'MiB', 'flat')
        for name, usage in mvstc['processes'].items():
            figure(f'peak_rss_mib_{name}_4s', usage['peak_rss_bytes'] / 2**20, 'MiB', 'flat')
        load = max(FIGURES['recorder_load_msgs_per_s_pid'],
                   FIGURES['recorder_load_msgs_per_s_mvstc'])
        throughput = recorder_throughput(5000 if args.quick else 30000)
        figure('recorder_msgs_per_s', throughput, 'msgs/s', '>= 4 x recorder load')
        figure('recorder_headroom', throughput / load, 'x', '>= 4')
        bag = next((runs / 'circle_mvstc-4s-mvstc-0').glob('*/circle_mvstc'))
        from bench_bag_writers import load_messages, time_rosbags_writer, time_suite_writer
        messages = load_messages(bag)
        suite, _ = time_suite_writer(messages, runs)
        library, _ = time_rosbags_writer(messages, runs)
        figure('bag_writer_msgs_per_s_suite', suite, 'msgs/s')
        figure('bag_writer_msgs_per_s_rosbags', library, 'msgs/s')
    if not args.quick:
        _sub_benches()
    try:
        from bench_core import core_figures
    except ImportError:
        core_figures = None
    if core_figures is not None:
        core_figures(figure, quick=args.quick)
    if base_tree is not None:
        from bench_core import core_factors_vs_base
        core_factors_vs_base(figure, base_tree, args.base, rounds=2 if args.quick else 5)


def _deadline_goal(prefix: str, run: str, field: str) -> str:
    """The goal (issue 26) of a real-time run's deadline figure, against the empty loop's."""
    if run == 'empty':
        return "the machine's own limit"
    if run == 'remote':
        return (f'<= {prefix}_empty + 1,000 ppm' if field == 'missed_ppm'
                else f'<= 2 x {prefix}_empty + 10 µs') + ' (the remote stage, its own process)'
    goal = (f'<= {prefix}_empty + 100 ppm' if field == 'missed_ppm'
            else f'<= 2 x {prefix}_empty + 10 µs')
    return goal + (' (watched live)' if run == 'live' else '')


SUB_BENCHES = (
    (['bench_live.py', '--rounds', '5'], {
        'lockstep_ratio_mvstc_live': ('', 'with the live bridge and a subscribed client'),
        'lockstep_ratio_mvstc_live_over_plain': ('', '>= 0.95 (paired with the run without)'),
        'export_foxglove_s': ('s', '<= 5 (a 4 s run)')}),
    (['bench_realtime.py', '--nodes', '--rounds', '2', '--periods', '100000',
      '--max-runs', '3'], {
        **{f'rt_{run}_{field}': (unit, _deadline_goal('rt', run, field))
           for run in ('empty', 'loop', 'remote', 'live')
           for field, unit in (('missed_ppm', 'ppm'), ('p999_late_us', 'µs'))},
        **{f'rt_{run}_{field}': ('µs', f'the I/O latency, {what}')
           for run, what in (('loop', 'in-process'), ('remote', 'the remote stage'))
           for field in ('p50_io_us', 'p999_io_us')},
        'rt_max_factor': ('x', '>= 20 (pace max, recorder on)')}),
    # The same on SCHED_FIFO (the loop thread's, the empty loop's too): the normal
    # scheduler's misses are mostly the machine's, and vary between rounds by more than
    # the goal; on SCHED_FIFO the empty loop misses some 100 ppm, so the loop's own show.
    (['bench_realtime.py', '--nodes', '--rounds', '2', '--periods', '100000',
      '--max-runs', '0', '--realtime-priority', '50', '--prefix', 'rt_fifo'], {
        f'rt_fifo_{run}_{field}': (unit, 'SCHED_FIFO 50: ' + _deadline_goal('rt_fifo', run, field))
        for run in ('empty', 'loop', 'live')
        for field, unit in (('missed_ppm', 'ppm'), ('p999_late_us', 'µs'))}),
    (['bench_sweep.py'], {
        'sweep_cases_per_s_serial': ('cases/s', 'the 4 s circle, one process'),
        'sweep_cases_per_s_dask': ('cases/s', 'LocalCluster, 2 workers'),
        'sweep_speedup': ('x', '>= 1.8 (limit 2.0)'),
        'sweep_speedup_limit': ('x', 'two plain processes, the same round'),
        'sweep_startup_s': ('s', 'the cluster and its warm-up, excluded above')}),
)
"""The benches of their own make targets whose headline figures make bench repeats: the
script (in tools/), and the figures kept from its ``name=value`` lines, with unit and goal."""


def _sub_benches() -> None:
    """Run each of :data:`SUB_BENCHES` as a process and keep its headline figures (a bench
    whose script is missing, or that fails, is a line in the table, not the end of make
    bench)."""
    for command, keep in SUB_BENCHES:
        script = ROOT / 'tools' / command[0]
        if not script.exists():
            continue
        print(f'-- {command[0]}', flush=True)
        process = subprocess.Popen([sys.executable, str(script), *command[1:]],
                                   stdout=subprocess.PIPE, text=True, env=_environment())
        values = {}
        for line in process.stdout:
            name, equals, value = line.strip().partition('=')
            if equals and name in keep:
                values[name] = value
        if process.wait() != 0:
            TABLE.append((command[0], f'failed (exit {process.returncode})', '', ''))
        for name, (unit, goal) in keep.items():
            if name in values:
                try:
                    figure(name, float(values[name]), unit, goal)
                except ValueError:
                    figure(name, values[name], unit, goal)


if __name__ == '__main__':
    raise SystemExit(main())

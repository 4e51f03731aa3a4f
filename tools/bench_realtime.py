"""Deadline figures of the paced loop on this machine (docs/realtime.md), as name=value lines.

``--nodes`` (make bench-realtime; make bench's rt_* figures): through ROS, the loop node in
the real-time mode with the trajectory node and the recorder, started by the orchestrator
(run_experiment) on the paper's circle with MVSTC (circle_mvstc_realtime, lengthened to
``--periods``). Rounds of four runs, alternated: the empty loop in the loop node's place
(``bench.empty_loop``: the same deadline wait and stamps, no law and no stage, its blocks
published as usual), the loop node with the law and the simulated stage, and the loop node
with the remote stage (``stage: remote``: the remote_stage process over UDP on the
loopback), and the loop node (simulated stage) watched live: a live bridge beside it with a
WebSocket client subscribed to every channel (``tools/bench_live.py``'s). The figures
come from each run's recording (its summary's deadline section). Then
``--max-runs`` runs of the 4 s circle at pace max, recorder on: their real-time factor, 4 s
over the paced wall time. Prints per run, then medians and counts: rt_empty_missed_ppm,
rt_loop_missed_ppm, rt_remote_missed_ppm, rt_live_missed_ppm, rt_*_p999_late_us,
rt_*_p50_io_us and rt_*_p999_io_us (the I/O latency), rt_max_factor.

    python tools/bench_realtime.py --nodes [--rounds 3] [--periods 200000] [--max-runs 3]
                                   [--realtime-priority 0] [--prefix rt]

Without ``--nodes``, ROS-free: rounds of N periods of 100 µs at real time, alternating: the
empty loop (the deadline wait and the stamps only: the machine's own limit under its
current load) and the loop with the law and the simulated stage (PID or MVSTC on the
circle, paced_pid / paced_supervised); each in blocks of 10,000 steps, one compiled call
each without the GIL, the thread's timer slack at 1 ns. Also the deadline wait's sleep
alone (no spin margin) to show the wake-up lateness the margin covers. Prints per round,
then the medians over the rounds.

    python tools/bench_realtime.py [--rounds 3] [--periods 200000] [--law mvstc]
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import plant_config
from pos_realtime.clock import DEFAULT_SPIN_NS, monotonic_ns, set_timer_slack_ns
from pos_realtime.deadline import deadline_stats
from pos_realtime.loop import new_timing, paced_empty, run_paced
from pos_realtime.seam import SimulatedStage
from pos_trajectory.shapes import Ellipse

import bench_live  # tools/bench_live.py: the live client

TS = 1e-4
BLOCK = 10_000
ROOT = Path(__file__).resolve().parents[1]
NODE_RUNS = ('rt_empty', 'rt_loop', 'rt_remote', 'rt_live')
"""The runs of a round through the nodes, in their order."""
_IO_FIELDS = ('p50_io_us', 'p999_io_us', 'max_io_us')
"""The I/O latency's figures of a summary's deadline section (sensors read to drive
written)."""


def _empty(periods, spin_ns):
    lateness = np.zeros(periods, dtype=np.int64)
    io_latency = np.zeros(periods, dtype=np.int64)
    missed = np.zeros(periods, dtype=bool)
    timing = new_timing(monotonic_ns() + 1_000_000, 100_000, spin_ns)
    for start in range(0, periods, BLOCK):
        paced_empty(start, min(start + BLOCK, periods), timing, lateness, io_latency, missed)
    return deadline_stats(lateness, missed, io_latency)


def _loop(periods, law_name):
    values = dict(PARAMETERS.defaults(), control_law=law_name)
    law = make_control_law(values, TS)
    stage = SimulatedStage(plant_config(PLANT_PARAMETERS.defaults(), TS, 1))
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    reference = np.column_stack(shape.sample(np.arange(periods + 1) * TS))
    run = run_paced(stage, law, reference, periods, pace=1.0, block_steps=BLOCK)
    return deadline_stats(run.lateness_ns, run.missed)


def _remote(periods):
    """The PID over a remote_stage process for ``periods`` of its clock: (the stage's own
    wake-up lateness, the loop's deadline statistics, the stage's late commands)."""
    from pos_realtime.remote_stage import RemoteStageClient, run_remote
    with tempfile.TemporaryDirectory() as directory:
        report = Path(directory) / 'stage.npz'
        stage = subprocess.Popen([sys.executable, '-m', 'pos_realtime.remote_stage', '--port',
                                  '0', '--link-timeout-s', '1', '--report', str(report)],
                                 stdout=subprocess.PIPE, text=True)
        try:
            port = int(stage.stdout.readline().rsplit(':', 1)[1])
            client = RemoteStageClient(('127.0.0.1', port), TS, timeout_s=5.0)
            law = make_control_law(dict(PARAMETERS.defaults(), control_law='pid'), TS)
            try:
                run = run_remote(client, law, np.zeros((periods + 1, 2)), periods)
            finally:
                client.close()
            stage.terminate()
            stage.wait(timeout=30)
            record = np.load(report)
            own = deadline_stats(record['lateness_ns'], np.zeros(int(record['steps']), bool))
            late = int(record['late'])
        finally:
            if stage.poll() is None:
                stage.kill()
                stage.wait()
            stage.stdout.close()
    stamped = run.lateness_ns != np.iinfo(np.int64).min
    return own, deadline_stats(run.lateness_ns[stamped], run.missed[stamped]), run, late


def _experiment(directory: Path, name: str, duration_s: float, pace: str, loop: dict,
                live: bool = False) -> Path:
    """circle_mvstc_realtime written under ``directory`` for ``duration_s`` at ``pace``, its
    params files made absolute, the loop node's parameters ``loop``; with ``live``, the
    live bridge as the run's ``nodes.live`` entry on a free port."""
    import yaml
    document = yaml.safe_load((ROOT / 'config/experiments/circle_mvstc_realtime.yaml')
                              .read_text())
    section = document['experiment']
    section.update(name=name, duration_s=duration_s, pace=pace, output_dir=str(directory),
                   report_window_s=[0.0, duration_s], stall_timeout_s=30.0)
    for node in section['nodes'].values():
        files = node['params_file']
        node['params_file'] = ([str(ROOT / f) for f in files] if isinstance(files, list)
                               else str(ROOT / files))
    section['nodes']['loop'] = {'package': 'pos_realtime', 'executable': 'loop_node',
                                'parameters': loop}
    if live:
        section['nodes']['live'] = {'package': 'pos_live', 'executable': 'live_bridge',
                                    'node_name': 'live_bridge', 'parameters': {'port': 0}}
    if loop.get('stage') == 'remote':
        # The safety step's checks on the readings off: the figure is the link's timing, and
        # MVSTC with a sample of delay it was not told of (a stage process late on a loaded
        # machine gives it one) trips the envelope (docs/safety.md) and ends the run.
        section['nodes']['controller']['parameters'] = {'safety.enabled': False}
    path = directory / f'{name}.yaml'
    path.write_text(yaml.safe_dump(document))
    return path


def _node_run(directory: Path, name: str, duration_s: float, pace: str, loop: dict,
              live: bool = False):
    """One run through the orchestrator; its summary (summary.yaml) as a dict. With
    ``live``, the live bridge runs beside the loop node with a WebSocket client subscribed to
    every channel (``tools/bench_live.py``'s), and the summary gains ``live_messages``, the
    data messages the client got.

    Raises
    ------
    RuntimeError
        The run failed (its last line).
    """
    import yaml
    from ament_index_python.packages import get_package_prefix
    run = Path(get_package_prefix('pos_experiment')) / 'lib/pos_experiment/run_experiment'
    path = _experiment(directory, name, duration_s, pace, loop, live)
    process = subprocess.Popen([str(run), str(path), '--no-plots', '--quiet'],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    counts: dict = {}
    finish = (bench_live.watch_bridge(directory, process, counts, f'{name}-*')
              if live else None)
    stdout, stderr = process.communicate()
    if finish is not None:
        finish()
    if process.returncode != 0:
        lines = (stderr.strip() or stdout.strip() or '?').splitlines()
        raise RuntimeError(f'{name}: run_experiment exited with {process.returncode}: '
                           f'{lines[-1]}')
    run_directory = sorted(directory.glob(f'{name}-*/summary.yaml'))[-1].parent
    summary = yaml.safe_load((run_directory / 'summary.yaml').read_text())
    if loop.get('realtime_priority') and "the loop's thread runs on SCHED_FIFO" not in (
            run_directory / 'logs' / 'loop.log').read_text(errors='replace'):
        # Refused (no CAP_SYS_NICE): the run went on the normal scheduler, and its figures
        # are not SCHED_FIFO's.
        raise RuntimeError(f'{name}: the loop thread did not get SCHED_FIFO (its log says '
                           'why)')
    if live:
        summary['live_messages'] = counts.get('messages', 0)
    return summary


def _load_remote_kernels() -> None:
    """The loop node's remote kernels compiled into numba's cache here (a loop node that
    compiles them itself before READY, on a loaded machine, may take longer than the
    orchestrator waits for it)."""
    from pos_plant_sim.plant import StagePlant
    from pos_realtime.remote_link import load_kernel
    plant = StagePlant(plant_config(PLANT_PARAMETERS.defaults(), TS, 1))
    for law_name in ('pid', 'mvstc'):
        load_kernel(make_control_law(dict(PARAMETERS.defaults(), control_law=law_name), TS),
                    plant.state)


def _nodes(args) -> None:
    """The figures through ROS (module docstring), named ``rt_...`` or, with ``--prefix``,
    ``<prefix>_...``."""
    duration = args.periods * TS

    def label(name: str) -> str:
        return args.prefix + name[len('rt'):]
    # The remote stage's link watchdogs long (1 s, 2 s): the figure is the link's timing
    # over 20 s, and the Python stage process, stalled for tens of ms by a loaded machine,
    # trips the default ones (that is their job: test_loop_node_remote).
    # And the missed-deadline watchdog off in every run: under the other agents' load the
    # machine stalls the loop for more than max_missed_in_row (0.1 s) now and then, which
    # would end a 20 s run early (three of three runs did in this session).
    free = {'max_missed_in_row': 0}
    if args.realtime_priority:           # every run's loop thread, the empty loop's too
        free['realtime_priority'] = args.realtime_priority
    loops = {'rt_empty': {**free, 'bench.empty_loop': True}, 'rt_loop': free,
             'rt_remote': {**free, 'stage': 'remote', 'remote.timeout_s': 1.0,
                           'remote.stage.link_timeout_s': 2.0,
                           **({'remote.stage.realtime_priority': args.realtime_priority}
                              if args.realtime_priority else {})},
             'rt_live': free}
    print(f'periods={args.periods}')
    print(f'rounds={args.rounds}')
    print(f'cpus={os.cpu_count()}')
    print(f'load_1min={os.getloadavg()[0]:.2f}')
    _load_remote_kernels()
    figures = {name: [] for name in NODE_RUNS}
    with tempfile.TemporaryDirectory() as directory:
        directory = Path(directory)
        for round_ in range(args.rounds):
            for name in NODE_RUNS:
                try:
                    summary = _node_run(directory, f'{name}_{round_}', duration, 'realtime',
                                        loops[name], live=name == 'rt_live')
                    if 'live_messages' in summary:
                        print(f"{label(name)}_round{round_}_live_messages="
                              f"{summary['live_messages']}")
                except RuntimeError as error:       # counted, the other runs go on
                    print(f'{label(name)}_round{round_}_failed={error}')
                    continue
                deadline = summary['deadline']
                figures[name].append(deadline)
                for field in ('p50_late_us', 'p999_late_us', 'max_late_us', 'missed_ppm',
                              'longest_missed_run', 'steps', *_IO_FIELDS):
                    if field in deadline:
                        print(f'{label(name)}_round{round_}_{field}={deadline[field]:g}')
                print(f"{label(name)}_round{round_}_paced_wall_s={summary['paced_wall_s']:.4f}")
        factors = []
        for run in range(args.max_runs):
            summary = _node_run(directory, f'rt_max_{run}', 4.0, 'max', {})
            factors.append(4.0 / summary['paced_wall_s'])
            print(f'{label("rt_max")}_run{run}_factor={factors[-1]:.2f}')
    for name, runs in figures.items():
        print(f'{label(name)}_runs={len(runs)}')
        if not runs:
            continue
        for field in ('missed_ppm', 'p999_late_us', 'p50_late_us', 'max_late_us',
                      *_IO_FIELDS):
            if all(field in r for r in runs):
                print(f'{label(name)}_{field}='
                      f'{statistics.median(r[field] for r in runs):.2f}')
        print(f'{label(name)}_missed_total={sum(r["missed"] for r in runs)}')
        print(f'{label(name)}_steps_total={sum(r["steps"] for r in runs)}')
    if factors:
        print(f'{label("rt_max")}_factor={statistics.median(factors):.2f}')
    print(f'load_1min_end={os.getloadavg()[0]:.2f}')


def _print(name, stats):
    print(f'{name}_p50_late_us={stats.p50_late_us:.2f}')
    print(f'{name}_p999_late_us={stats.p999_late_us:.2f}')
    print(f'{name}_max_late_us={stats.max_late_us:.1f}')
    print(f'{name}_missed_ppm={stats.missed_ppm:.1f}')
    print(f'{name}_longest_missed_run={stats.longest_missed_run}')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--periods', type=int, default=200_000)
    parser.add_argument('--law', choices=('pid', 'mvstc'), default='mvstc')
    parser.add_argument('--remote-periods', type=int, default=0)
    parser.add_argument('--nodes', action='store_true',
                        help='through ROS: the loop node, trajectory and recorder')
    parser.add_argument('--max-runs', type=int, default=3,
                        help='with --nodes: pace max runs for rt_max_factor')
    parser.add_argument('--realtime-priority', type=int, default=0,
                        help="with --nodes: the loop node's realtime_priority (SCHED_FIFO), "
                             "and the remote stage's; a run whose loop thread was refused it "
                             "counts as failed")
    parser.add_argument('--prefix', default='rt',
                        help='with --nodes: the figures are named <prefix>_empty_..., ...')
    args = parser.parse_args()
    if args.nodes:
        _nodes(args)
        return
    set_timer_slack_ns(1)
    _empty(1000, DEFAULT_SPIN_NS), _loop(1000, args.law)          # compiled before timing
    print(f'periods={args.periods}')
    print(f'rounds={args.rounds}')
    print(f'spin_ns={DEFAULT_SPIN_NS}')
    print(f'cpus={os.cpu_count()}')
    print(f'load_1min={os.getloadavg()[0]:.2f}')
    rounds = {'rt_empty': [], 'rt_loop': []}
    for round_ in range(args.rounds):
        for name, run in (('rt_empty', lambda: _empty(args.periods, DEFAULT_SPIN_NS)),
                          ('rt_loop', lambda: _loop(args.periods, args.law))):
            cpu, wall = time.process_time(), time.perf_counter()
            stats = run()
            cpu_share = (time.process_time() - cpu) / (time.perf_counter() - wall)
            rounds[name].append(stats)
            _print(f'{name}_round{round_}', stats)
            print(f'{name}_round{round_}_cpu_share={cpu_share:.2f}')
    for name, runs in rounds.items():
        for field in ('p50_late_us', 'p999_late_us', 'max_late_us', 'missed_ppm') * bool(runs):
            median = statistics.median(getattr(s, field) for s in runs)
            print(f'{name}_{field}_median={median:.2f}')
    sleep_only = _empty(min(args.periods, 20_000), 0)
    _print('sleep_only', sleep_only)
    if args.remote_periods:
        own, loop, run, late = _remote(args.remote_periods)
        _print('remote_stage_own', own)
        _print('rt_remote_read', loop)
        print(f'rt_remote_missed_ppm={1e6 * run.missed.mean():.1f}')
        print(f'rt_remote_skipped_steps={int(np.count_nonzero(np.isnan(run.u[:, 0])))}')
        print(f'rt_remote_late_commands={late}')


if __name__ == '__main__':
    main()

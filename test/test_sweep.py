"""The sweep tool (pos_simulation.sweep): specs refused before anything runs, a case's row as
the ROS-free loop and the recording's metrics give it, the same table bit for bit from every
scheduler, re-runs that skip what is done, and lost or failed cases as rows (ROS-free).

The local-cluster schedulers with worker processes, and a worker killed mid-sweep, are in
``test_sweep_cluster.py`` (marked long: a process cluster takes seconds to start here).
"""

import json
import math
import re
import struct
from dataclasses import replace
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from harness import ROOT
from pos_analysis.metrics import tracking_error_stats
from pos_simulation import sweep as sweep_tool
from pos_simulation.experiment import load_experiment
from pos_simulation.simulation import run_experiment
from pos_simulation.sweep import main, run_sweep
from pos_simulation.sweep_cases import run_batch
from pos_simulation.sweep_spec import SweepSpecError, load_spec
from pos_simulation.sweep_store import LOST, PARTS

EXPERIMENTS = ROOT / 'config' / 'experiments'
SPEC = f"""
sweep:
  name: small
  experiment: [{EXPERIMENTS}/circle_pid.yaml, {EXPERIMENTS}/circle_mvstc_loaded.yaml]
  duration_s: 0.6
  grid:
    plant.hysteresis_model: [bouc_wen, prandtl_ishlinskii]
    plant.sensor_noise_rms_m: [0.0, 2.0e-9]
  seeds: [1, 2]
  metrics:
    max_error_urad: {{of: max_abs_error, window_s: [0.3, 0.6]}}
    rms_x_urad: {{of: rms_error, axis: x, window_s: report}}
"""
"""16 cases of 0.6 s: both laws' kernels (the PID's and the supervised MVSTC's), a label
axis and a number axis (a heat map), two seeds."""
IGNORED = ('wall_s',)
"""The one column that is no function of the case: its wall time."""


def write_spec(tmp_path: Path, text: str = SPEC, name: str = 'spec.yaml') -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def rows_of(table):
    """The table's rows without the wall time, floats as their bits (NaN equal to NaN)."""
    def bits(value):
        return struct.pack('<d', value) if isinstance(value, float) else value
    return [{name: bits(value) for name, value in row.items() if name not in IGNORED}
            for row in table.to_pylist()]


@pytest.fixture(scope='module')
def thread_client():
    """One in-process cluster (LocalCluster(processes=False), two threads) for the module."""
    from distributed import Client
    from pos_simulation.sweep_dask import local_cluster
    cluster = local_cluster(1, threads_per_worker=2, processes=False)
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """The small spec's table from Dask's synchronous scheduler."""
    directory = tmp_path_factory.mktemp('reference')
    spec = load_spec(write_spec(directory))
    return run_sweep(spec, directory / 'out', 'synchronous', progress=False, plots=True)


BAD_SPECS = {
    'unknown parameter': ('plant.hysteresis_modle: [bouc_wen]', "unknown parameter "
                          "'plant.hysteresis_modle'"),
    'unknown role': ('stage.hysteresis_model: [bouc_wen]', "unknown role 'stage'"),
    'value out of range': ('controller.mvstc.rho: [10.0, -1.0]',
                           r"parameter 'mvstc.rho' = -1.0: allowed a double in \[0, 1e\+06\]"),
    'wrong type': ('controller.mvstc.rho: [10]', "expected a double"),
    'bad choice': ('plant.hysteresis_model: [bouc]', "allowed one of 'none'"),
    'empty axis': ('plant.hysteresis_model: []', 'no values: an empty grid runs nothing'),
}


@pytest.mark.parametrize('name', list(BAD_SPECS))
def test_if_a_spec_is_bad_then_one_line_exit_2_and_nothing_written(tmp_path, capsys, name):
    axis, message = BAD_SPECS[name]
    text = SPEC.replace('plant.sensor_noise_rms_m: [0.0, 2.0e-9]', axis)
    output = tmp_path / 'out'
    assert main([str(write_spec(tmp_path, text)), '--output', str(output)]) == 2
    error = capsys.readouterr().err
    assert error.count('\n') == 1 and error.startswith('sweep: ')
    assert re.search(message, error), error
    assert not output.exists()


@pytest.mark.parametrize('change, message', [
    (('rms_error, axis: x', 'rmse, axis: x'), "unknown metric 'rmse'; allowed: max_abs_error"),
    (('window_s: [0.3, 0.6]', 'window_s: [0.7, 0.9]'), r'window \[0.7, 0.9\] s: expected'),
    (('  grid:\n    plant.hysteresis_model: [bouc_wen, prandtl_ishlinskii]\n'
      '    plant.sensor_noise_rms_m: [0.0, 2.0e-9]\n', '  grid: {}\n'), 'an empty grid'),
    (('seeds: [1, 2]', 'seeds: [1, -2]'), r'-2: a seed is an integer in \[0, 2\^63\)'),
    (('duration_s: 0.6', 'duration_s: 0.6\n  colour: red'), "unknown key 'colour'"),
    (('duration_s: 0.6', 'duration_s: 0.6\n  through_nodes: {every: 0}'),
     r"through_nodes: \{'every': 0\}: expected true, false or \{every: N\}"),
    (('duration_s: 0.6', 'duration_s: 0.6\n  through_nodes: {each: 2}'),
     r"through_nodes: \{'each': 2\}: expected"),
    (('duration_s: 0.6', 'duration_s: 0.6\n  through_nodes: yes please'),
     "through_nodes: 'yes please': expected"),
])
def test_if_a_metric_window_seed_or_grid_is_bad_then_the_spec_is_refused(tmp_path, capsys,
                                                                          change, message):
    output = tmp_path / 'out'
    assert main([str(write_spec(tmp_path, SPEC.replace(*change))), '--output',
                 str(output)]) == 2
    error = capsys.readouterr().err
    assert error.count('\n') == 1 and re.search(message, error), error
    assert not output.exists()
    with pytest.raises(SweepSpecError):
        load_spec(write_spec(tmp_path, SPEC.replace(*change)))


def test_if_a_case_runs_then_its_row_is_the_loop_and_the_metrics_of_the_experiment_file(
        reference):
    """Each row equals the experiment file run by run_experiment with the same overrides
    and its error statistics (the recording's), bit for bit: no arithmetic of the tool's
    own, and the parameters resolved once equal the files read per case."""
    rows = reference.table.to_pylist()
    assert len(rows) == 16 and [row['case'] for row in rows] == list(range(16))
    for row in (rows[0], rows[7], rows[9], rows[15]):
        config = load_experiment(EXPERIMENTS / f'{row["experiment"].rsplit("/", 1)[1]}',
                                 {'seed': row['seed'], 'duration_s': 0.6})
        plant = replace(config.nodes['plant'], parameters={
            'hysteresis_model': row['plant.hysteresis_model'],
            'sensor_noise_rms_m': row['plant.sensor_noise_rms_m']})
        run = run_experiment(replace(config, nodes={**config.nodes, 'plant': plant}))
        assert run.trip is None and row['status'] == 'ok'
        both = tracking_error_stats(run.data.steps, run.data.truth_rad, run.data.reference_rad,
                                    run.data.sample_period_s, (0.3, 0.6))
        assert row['max_error_urad'] == max(both['x'].max_abs_urad, both['y'].max_abs_urad)
        report = tracking_error_stats(run.data.steps, run.data.truth_rad,
                                      run.data.reference_rad, run.data.sample_period_s,
                                      config.report_window_s)
        assert row['rms_x_urad'] == report['x'].rms_urad
        configuration = json.loads(row['config'])
        assert configuration['experiment']['seed'] == row['seed']
        assert configuration['plant']['hysteresis_model'] == row['plant.hysteresis_model']
    # Seeds differ in their noise: a seed that changed nothing would be a bug.
    assert rows[2]['max_error_urad'] != rows[3]['max_error_urad']


def test_if_run_serially_or_on_threads_then_the_table_is_the_synchronous_one_bit_for_bit(
        tmp_path, reference, thread_client):
    spec = load_spec(write_spec(tmp_path))
    serial = run_sweep(spec, tmp_path / 'serial', 'serial', batch_size=3, progress=False,
                       plots=False)
    threads = run_sweep(spec, tmp_path / 'threads', thread_client, batch_size=3,
                        progress=False, plots=False)
    assert rows_of(serial.table) == rows_of(reference.table)
    assert rows_of(threads.table) == rows_of(reference.table)
    written = pq.read_table(tmp_path / 'threads' / 'results.parquet')
    assert rows_of(written) == rows_of(reference.table)
    csv = (tmp_path / 'threads' / 'results.csv').read_text().splitlines()
    assert len(csv) == 17 and csv[0].startswith('"case","key","experiment"')


def test_if_the_sweep_has_two_grid_axes_then_it_draws_each_metric_and_a_heat_map(reference):
    names = sorted(path.name for path in reference.figures)
    assert 'max_error_urad_heatmap.png' not in names     # three axes with the experiment
    assert 'max_error_urad_vs_plant_sensor_noise_rms_m.png' in names
    assert all(path.stat().st_size > 10_000 for path in reference.figures)
    summary = (reference.figures[0].parents[1] / 'summary.md').read_text()
    assert '16 cases: 16 ok.' in summary and '## max_error_urad: median over seeds' in summary


def test_if_a_grid_has_two_axes_then_a_heat_map_is_drawn(tmp_path):
    text = SPEC.replace(f'[{EXPERIMENTS}/circle_pid.yaml, {EXPERIMENTS}/'
                        'circle_mvstc_loaded.yaml]', f'{EXPERIMENTS}/circle_pid.yaml')
    text = text.replace('duration_s: 0.6', 'duration_s: 0.35').replace(
        '[0.3, 0.6]', '[0.3, 0.35]').replace('seeds: [1, 2]', 'seeds: [1]')
    outcome = run_sweep(load_spec(write_spec(tmp_path, text)), tmp_path / 'out', 'serial',
                        progress=False)
    assert (tmp_path / 'out' / 'figures' / 'max_error_urad_heatmap.png') in outcome.figures


def test_if_run_again_then_finished_cases_are_skipped_and_a_missing_part_is_redone(
        tmp_path, reference, monkeypatch):
    spec = load_spec(write_spec(tmp_path))
    output = tmp_path / 'out'
    first = run_sweep(spec, output, 'synchronous', batch_size=4, progress=False, plots=False)
    assert (first.computed, first.skipped) == (16, 0)
    again = run_sweep(spec, output, 'synchronous', progress=False, plots=False)
    assert (again.computed, again.skipped) == (0, 16)
    assert rows_of(again.table) == rows_of(reference.table)
    parts = sorted((output / PARTS).glob('part-*.parquet'))
    assert len(parts) == 4
    parts[1].unlink()
    redone = run_sweep(spec, output, 'synchronous', progress=False, plots=False)
    assert (redone.computed, redone.skipped) == (4, 12)
    assert rows_of(redone.table) == rows_of(reference.table)
    # Another machine or another version of the code: nothing is reused.
    other = {**sweep_tool.machine_fingerprint(), 'suite_sources': 'another version'}
    monkeypatch.setattr(sweep_tool, 'machine_fingerprint', lambda: other)
    moved = run_sweep(spec, output, 'synchronous', progress=False, plots=False)
    assert (moved.computed, moved.skipped) == (16, 0)
    assert set(moved.table.column('key').to_pylist()).isdisjoint(
        first.table.column('key').to_pylist())


class DeadWorker:
    """What Dask's KilledWorker names: the worker that died last."""

    address = 'inproc://dead-worker'


def kills_case_5(batch):
    """A batch function whose case 5 kills its worker every time, as Dask reports it once its
    retries are spent (``KilledWorker``)."""
    from distributed import KilledWorker
    if any(task.index == 5 for task in batch):
        raise KilledWorker('sweep-batch', DeadWorker(), 3)
    return run_batch(batch)


def test_if_a_case_kills_its_worker_repeatedly_then_it_is_a_lost_row_and_a_rerun_completes(
        tmp_path, reference, thread_client):
    spec = load_spec(write_spec(tmp_path))
    output = tmp_path / 'out'
    lossy = run_sweep(spec, output, thread_client, batch_size=4, progress=False, plots=False,
                      function=kills_case_5)
    statuses = lossy.table.column('status').to_pylist()
    assert len(statuses) == 16 and lossy.lost == 1
    assert statuses[5] == LOST and statuses.count('ok') == 15
    assert 'KilledWorker' in lossy.table.column('error').to_pylist()[5]
    assert math.isnan(lossy.table.column('max_error_urad').to_pylist()[5])
    complete = run_sweep(spec, output, thread_client, progress=False, plots=False)
    assert (complete.computed, complete.skipped, complete.lost) == (1, 15, 0)
    assert rows_of(complete.table) == rows_of(reference.table)


def test_if_a_case_cannot_be_built_then_it_is_a_failed_row_with_its_error(tmp_path):
    text = SPEC.replace('plant.sensor_noise_rms_m: [0.0, 2.0e-9]',
                        'controller.mvstc.form: [explicit, implicit]').replace(
        f'[{EXPERIMENTS}/circle_pid.yaml, {EXPERIMENTS}/circle_mvstc_loaded.yaml]',
        f'{EXPERIMENTS}/circle_mvstc_loaded.yaml').replace('seeds: [1, 2]', 'seeds: [1]')
    outcome = run_sweep(load_spec(write_spec(tmp_path, text)), tmp_path / 'out', 'serial',
                        progress=False, plots=False)
    rows = outcome.table.to_pylist()
    assert [row['status'] for row in rows] == ['ok', 'failed', 'ok', 'failed']
    assert rows[1]['error'].startswith('ControllerConfigError: ') and '\n' not in rows[1]['error']
    assert 'implicit' in rows[1]['error']
    assert math.isnan(rows[1]['max_error_urad'])


def test_if_the_shipped_specs_are_read_then_they_list_the_report_s_cases():
    """config/sweeps/: the report's tables (40 + 420 + 3 + 80 cases, as the hand-written
    loops ran) and the rho x loaded-frequency study (8 x 8 x 20)."""
    from pos_simulation.sweeps import ADAPT_EVERYTHING, REPORT_SWEEPS, sweep_spec_path
    counts = {name: len(load_spec(sweep_spec_path(name)).cases)
              for name in (*REPORT_SWEEPS, 'rho_loaded_frequency')}
    assert counts == {'loaded_seeds': 40, 'mount_times': 420, 'late_mount': 3,
                      'uncertainty': 80, 'rho_loaded_frequency': 1280}
    mounts = load_spec(sweep_spec_path('mount_times'))
    for case in mounts.cases[::37]:
        mount = case.columns['plant.antenna_load_at_s']
        assert case.windows == ((mount + 0.3, 4.0), (mount + 1.0, 4.0))
        assert case.overrides['plant']['antenna_load_at_s'] == mount
    assert ADAPT_EVERYTHING == {'mvstc.model_switching': False, 'guard.saturated_steps': 6000,
                                'guard.max_prediction_error_urad': 200.0,
                                'guard.error_steps': 50}
    frequencies = sorted({case.columns['plant.loaded_frequency_hz'] for case in
                          load_spec(sweep_spec_path('rho_loaded_frequency')).cases})
    assert frequencies[0] == 60.0 and frequencies[-1] == 120.0 and len(frequencies) == 8


def test_if_cases_are_done_then_the_progress_bar_shows_count_rate_and_time_left(monkeypatch):
    """4 of 10 cases 2 s after the start, 1 of them skipped (done before): 1.5 cases/s, the 6
    left in 4 s."""
    import io
    from pos_simulation import sweep_dask
    clock = [100.0]
    monkeypatch.setattr(sweep_dask.time, 'monotonic', lambda: clock[0])
    stream = io.StringIO()
    bar = sweep_dask.Progress(10, skipped=1, stream=stream, every_s=0.0)
    bar.start()
    clock[0] = 102.0
    bar.update(3)
    assert stream.getvalue().strip() == ('[############..................] 4/10 cases  '
                                         '1.5 cases/s  4 s left')


def test_if_every_third_case_goes_through_the_nodes_then_those_are_marked_and_keyed_apart(
        tmp_path):
    plain = load_spec(write_spec(tmp_path, SPEC, 'plain.yaml'))
    subset = load_spec(write_spec(tmp_path, SPEC.replace(
        'duration_s: 0.6', 'duration_s: 0.6\n  through_nodes: {every: 3}'), 'subset.yaml'))
    marked = [case.index for case in subset.cases if case.through_nodes]
    assert marked == list(range(0, 16, 3)) and not subset.all_through_nodes
    assert all(case.columns['through_nodes'] == case.through_nodes for case in subset.cases)
    machine = {'cpu': 'test'}
    keys = [task.key for task in sweep_tool.case_tasks(plain, machine)]
    subset_keys = [task.key for task in sweep_tool.case_tasks(subset, machine)]
    assert [a == b for a, b in zip(keys, subset_keys, strict=True)] == [
        index not in marked for index in range(16)]


def test_each_case_through_the_nodes_runs_in_a_ros_domain_claimed_for_it(tmp_path):
    """Each run_experiment process is started in a domain of DOMAIN_IDS that is held for it
    while it runs (another claim of it is refused), is not this session's own, and is not
    the one the case before ran in."""
    import os
    import sys
    from pos_common.domains import DOMAIN_IDS
    from pos_simulation.sweep_nodes import run_batch_through_nodes
    fake = tmp_path / 'run_experiment'
    fake.write_text(f"""#!{sys.executable}
import os
from pos_common.domains import claim_domain_id
domain = int(os.environ['ROS_DOMAIN_ID'])
try:
    claim_domain_id(ids=[domain])
    held = 'free'
except RuntimeError:
    held = 'held'
with open({str(tmp_path / 'domains.txt')!r}, 'a') as out:
    out.write(f'{{domain}} {{held}}\\n')
raise SystemExit(3)
""")
    fake.chmod(0o755)
    spec = load_spec(write_spec(tmp_path, SPEC))
    tasks = sweep_tool.case_tasks(spec, {'cpu': 'test'})[:3]
    rows = run_batch_through_nodes(tasks, tmp_path / 'nodes', str(fake))
    assert [row['status'] for row in rows] == ['failed'] * 3
    assert rows[0]['error'] == 'run_experiment exited 3 and left no recording'
    seen = [line.split() for line in (tmp_path / 'domains.txt').read_text().splitlines()]
    assert len(seen) == 3 and all(held == 'held' for _, held in seen)
    assert all(int(domain) in DOMAIN_IDS and domain != os.environ['ROS_DOMAIN_ID']
               for domain, _ in seen)
    assert len({domain for domain, _ in seen}) == 3      # in turn: never the case before's

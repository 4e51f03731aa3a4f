"""The sweep tool through the nodes (``through_nodes: true``, or ``{every: N}`` for a subset):
a case run by run_experiment as a process gives the row the ROS-free loop gives, bit for bit
in every metric (marked nodes and long: a run through the nodes takes seconds here)."""

import struct

import pytest

from pos_simulation.sweep import run_sweep
from pos_simulation.sweep_spec import load_spec
from test_sweep import EXPERIMENTS, write_spec

pytestmark = [pytest.mark.nodes, pytest.mark.long]

SPEC = f"""
sweep:
  name: nodes
  experiment: {EXPERIMENTS}/circle_mvstc.yaml
  duration_s: 0.4
  grid:
    plant.hysteresis_model: [prandtl_ishlinskii]
  seeds: [3]
  metrics:
    max_error_urad: {{of: max_abs_error, window_s: [0.1, 0.4]}}
    rms_y_urad: {{of: rms_error, axis: y, window_s: report}}
"""


def test_if_a_case_runs_through_the_nodes_then_its_metrics_are_the_ros_free_ones(tmp_path):
    free = run_sweep(load_spec(write_spec(tmp_path, SPEC, 'free.yaml')), tmp_path / 'free',
                     'serial', progress=False, plots=False)
    nodes = run_sweep(load_spec(write_spec(tmp_path, SPEC + '  through_nodes: true\n',
                                           'nodes.yaml')), tmp_path / 'nodes', progress=False,
                      plots=False)
    row, through = free.table.to_pylist()[0], nodes.table.to_pylist()[0]
    assert through['status'] == 'ok', through['error']
    assert through['key'] != row['key']          # a run through the nodes is another case
    for metric in ('max_error_urad', 'rms_y_urad'):
        assert struct.pack('<d', through[metric]) == struct.pack('<d', row[metric]), metric
    assert 0.0 < row['max_error_urad'] < 1000.0
    assert list((tmp_path / 'nodes' / 'nodes').rglob('metadata.yaml'))


def test_if_every_second_case_goes_through_the_nodes_then_all_rows_are_the_ros_free_ones(
        tmp_path):
    text = SPEC.replace('seeds: [3]', 'seeds: [3, 4]')
    free = run_sweep(load_spec(write_spec(tmp_path, text, 'free.yaml')), tmp_path / 'free',
                     'serial', progress=False, plots=False)
    mixed = run_sweep(load_spec(write_spec(tmp_path, text + '  through_nodes: {every: 2}\n',
                                           'mixed.yaml')), tmp_path / 'mixed', 'synchronous',
                      progress=False, plots=False)
    rows, through = free.table.to_pylist(), mixed.table.to_pylist()
    assert [row['through_nodes'] for row in through] == [True, False]
    assert [row['status'] for row in through] == ['ok', 'ok'], through
    for row, other in zip(rows, through, strict=True):
        for metric in ('max_error_urad', 'rms_y_urad'):
            assert struct.pack('<d', other[metric]) == struct.pack('<d', row[metric]), metric
    assert len(list((tmp_path / 'mixed' / 'nodes').rglob('metadata.yaml'))) == 1

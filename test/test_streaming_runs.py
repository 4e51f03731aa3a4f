"""The analysis read in blocks against fb7a9c5's whole-recording path on real recordings:
several experiments run through the nodes (lockstep and the real-time loop node; steps,
staircases, a hysteresis cycle, a chirp, MVSTC's estimates, deadlines), each recording's
summary, signals and re-run comparison computed both ways (test_streaming_oracle).

Marked long (make test-long): about two minutes of runs on the 2-core machine.
"""

import numpy as np
import pytest

import test_streaming_oracle as oracle
from harness import ROOT
from pos_analysis.comparison import compare_recordings, first_divergence
from pos_analysis.summary import analyse_recording, load_signals, summarize
from pos_experiment.orchestrator import Orchestrator
from pos_simulation.experiment import load_experiment
from test_streaming import _same_summary

pytestmark = [pytest.mark.long, pytest.mark.nodes]

EXPERIMENTS = {                     # file: duration [s] (None: the file's own)
    'circle_mvstc': 1.5,
    'circle_mvstc_realtime': 1.5,
    'step_x_pid': None,
    'staircase_15urad_pid': None,
    'hysteresis_open_loop': None,
    'chirp_open_loop': 1.0,
}


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp('runs')
    results = {}
    for name, duration in EXPERIMENTS.items():
        overrides = {'output_dir': str(root)}
        if duration is not None:
            overrides['duration_s'] = duration
        config = load_experiment(ROOT / 'config' / 'experiments' / f'{name}.yaml', overrides)
        result = Orchestrator(config, progress=None, plots=False).run()
        assert result.ok, (name, result.failure, result.lost)
        results[name] = (config, result)
    return results


@pytest.mark.parametrize('name', list(EXPERIMENTS))
def test_if_a_real_recording_is_read_in_blocks_then_its_numbers_are_fb7a9c5s(runs, name):
    config, result = runs[name]
    bag = result.bag_dir
    whole = summarize(oracle.old_load_run(bag), config.report_window_s, config.metrics)
    streamed, _ = analyse_recording(bag, config.report_window_s, config.metrics,
                                    block_rows=1000)
    _same_summary(streamed, whole)
    assert streamed.steps == round(config.duration_s / config.sample_period_s)
    if config.pace is not None:
        assert streamed.deadline is not None and streamed.deadline.steps == streamed.steps
    old = oracle.old_load_signals(bag)
    new = load_signals(bag)
    for signal in old:
        assert np.array_equal(old[signal], new[signal], equal_nan=True), signal
    assert compare_recordings(bag, bag, block_rows=1000) == first_divergence(old, old)

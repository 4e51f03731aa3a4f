"""Every shipped experiment file runs through the separate nodes and prints its metrics.

Long experiments are shortened (duration and window overridden); the staircase and the
hysteresis cycle run in full, since their acceptance is a number: 15 urad resolved on both
axes, and the loop ratio the plant was calibrated to.
"""

import contextlib
import io
import math
from pathlib import Path

import pytest

from harness import ROOT
from pos_experiment.experiment import load_experiment
from pos_experiment.orchestrator import Orchestrator
from pos_analysis.summarize import main as summarize_main
from pos_analysis.summary import format_summary

EXPERIMENTS = sorted((ROOT / 'config' / 'experiments').glob('*.yaml'))
SHORTENED = {'duration_s': 0.3, 'report_window_s': [0.1, 0.3]}
FULL = {path.stem for path in EXPERIMENTS
        if path.stem.startswith(('staircase', 'hysteresis', 'step'))}


def test_if_the_experiments_are_listed_then_every_paper_experiment_has_a_file():
    names = {path.stem for path in EXPERIMENTS}
    assert {'step_x_pid', 'step_y_pid', 'staircase_15urad_pid', 'circle_pid', 'ellipse_pid',
            'hysteresis_open_loop', 'chirp_open_loop'} <= names


@pytest.mark.parametrize('path', EXPERIMENTS, ids=[p.stem for p in EXPERIMENTS])
def test_if_an_experiment_file_runs_then_it_completes_and_reports_its_metrics(
        tmp_path, path: Path):
    overrides = {'output_dir': str(tmp_path / 'runs'), 'stall_timeout_s': 10.0}
    if path.stem not in FULL:
        overrides.update(SHORTENED)
    config = load_experiment(path, overrides)
    result = Orchestrator(config, progress=None).run()
    assert result.ok, result.failure
    summary = result.summary
    text = format_summary(summary)
    assert summary.steps == config.total_steps
    assert (result.run_dir / 'plots' / 'tracking.png').is_file()
    metrics = config.metrics
    if 'step_response' in metrics:
        (step,) = summary.step_metrics
        assert step.axis == path.stem.split('_')[1]
        assert step.amplitude_urad == pytest.approx(200.0)
        assert math.isfinite(step.settling_time_s) and step.overshoot_percent < 10
        assert f'step {step.axis}' in text and (result.run_dir / 'plots/steps.png').is_file()
    if 'staircase' in metrics:
        assert [s.axis for s in summary.staircases] == ['x', 'y']
        size = 5.0 if '5urad' in path.stem.replace('15urad', '') else 15.0
        assert all(s.resolved and s.step_urad == pytest.approx(size)
                   for s in summary.staircases), text
        assert text.count('RESOLVED') == 2
    if 'hysteresis_loop' in metrics:
        (loop,) = summary.loops
        assert loop.input_amplitude_v == pytest.approx(5.0, rel=1e-3)
        assert loop.ratio == pytest.approx(0.13, abs=0.01)
        assert 'hysteresis x' in text
    if 'frequency_response' in metrics:
        assert 'xx' in summary.responses and 'Gxx' in text
    # The recording alone gives the same numbers (window and metrics stored in it).
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert summarize_main([str(result.bag_dir)]) == 0
    from_bag = [line for line in printed.getvalue().splitlines()
                if not line.startswith(('recording', 'messages'))]
    from_run = [line for line in text.splitlines()
                if not line.startswith(('recording', 'messages', 'complete'))]
    assert any(line.startswith('wall time') for line in from_bag)   # stored in the bag
    assert from_bag == from_run

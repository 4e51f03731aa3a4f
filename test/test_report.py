"""The reproduction report's verdict table, on hand-made summaries (ROS-free)."""

import pytest

from pos_analysis.metrics import AxisErrorStats, StepMetrics
from pos_analysis.report import ReportCase, ReportRun, write_report
from pos_analysis.summary import RunSummary

STAGE = 'Bouc-Wen, noise'


def _run(case, law, errors=None, step=None):
    errors = errors or (1.0, 1.0)
    summary = RunSummary('bag', 100, 1e-4, (0.0, 0.01),
                         {axis: AxisErrorStats(value, value / 2, 100)
                          for axis, value in zip('xy', errors, strict=True)}, {})
    if step is not None:
        summary.step_metrics = [StepMetrics('x', 0.01, 200.0, step[0], step[1], 1.0, 0.02)]
    return ReportRun(case, law, STAGE, summary, complete=True)


def test_if_the_laws_differ_then_the_verdict_names_the_better_one_and_by_how_much(tmp_path):
    circle = ReportCase('circle', 'Circle', 'paper')
    step = ReportCase('step_x', 'Step', 'paper')
    loaded = ReportCase('loaded', 'Loaded', 'paper')
    runs = [_run(circle, 'pid', (3.0, 3.2)), _run(circle, 'mvstc', (3.3, 3.5)),
            _run(step, 'pid', step=(0.0023, 3.9)), _run(step, 'mvstc', step=(0.0047, 0.9)),
            _run(loaded, 'pid', (14000.0, 9000.0)), _run(loaded, 'mvstc', (14.2, 17.1))]
    write_report(runs, [circle, step, loaded], tmp_path, 'now', 60.0, STAGE)
    text = (tmp_path / 'results.md').read_text()
    rows = [line for line in text.splitlines() if line.startswith('| ')]
    assert '| Circle | 3.20 µrad | 3.50 µrad | ≈ |' in rows           # within 10 %
    assert ('| Step | 2.3 ms settling, 3.9 % overshoot | 4.7 ms settling, 0.9 % overshoot '
            '| PID (2.0× smaller) |') in rows
    assert ('| Loaded | 14000.00 µrad (unstable) | 17.10 µrad | MVSTC (818.7× smaller) |'
            in rows)


@pytest.mark.long
def test_if_two_laws_ran_a_circle_then_the_comparison_is_drawn_from_their_recordings(
        tmp_path):
    """The PID-vs-MVSTC figure reads both recordings in blocks (test_streaming's
    recordings, ROS-free) and draws them from their envelopes."""
    from pos_analysis.report import _comparison_figure
    from pos_analysis.summary import analyse_recording
    from test_streaming import write_recording
    circle = ReportCase('circle', 'Circle', 'paper')
    runs = []
    for law, seed in (('pid', 1), ('mvstc', 2)):
        bag = write_recording(tmp_path / law, 3_000, seed=seed, realtime=False)
        summary, _ = analyse_recording(bag, (0.1, 0.3))
        runs.append(ReportRun(circle, law, STAGE, summary, complete=True, bag_dir=bag))
    _comparison_figure(runs, tmp_path / 'circle.png')
    assert (tmp_path / 'circle.png').stat().st_size > 10_000

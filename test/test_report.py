"""The reproduction report's verdict table, on hand-made summaries (ROS-free)."""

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

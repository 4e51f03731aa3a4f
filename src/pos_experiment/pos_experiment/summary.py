"""The summary of a run, computed from its recording alone (ROS-free)."""

from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import numpy as np

from pos_common.topic_names import REFERENCE, TRUTH
from pos_experiment.bag import BagReader
from pos_experiment.metrics import AxisErrorStats, align_by_step, tracking_error_stats

__all__ = ['RunSummary', 'summarize_bag', 'format_summary']


@dataclass
class RunSummary:
    """What a run did, from its bag."""

    bag: str
    steps: int
    sample_period_s: float
    window_s: Tuple[float, float]
    errors: Dict[str, AxisErrorStats]
    topic_counts: Dict[str, int]
    wall_time_s: Optional[float] = None
    real_time_factor: Optional[float] = None
    notes: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {
            'bag': self.bag, 'steps': self.steps, 'sample_period_s': self.sample_period_s,
            'simulated_time_s': self.steps * self.sample_period_s,
            'window_s': list(self.window_s),
            'tracking_error_urad': {axis: {'max_abs': s.max_abs_urad, 'rms': s.rms_urad,
                                           'samples': s.samples}
                                    for axis, s in self.errors.items()},
            'topic_counts': dict(self.topic_counts),
            'wall_time_s': self.wall_time_s, 'real_time_factor': self.real_time_factor,
            'notes': list(self.notes),
        }


def summarize_bag(path, window_s: Tuple[float, float]) -> RunSummary:
    """Read truth and reference from the bag at ``path`` and compute the summary.

    Raises
    ------
    BagError
        The recording is missing, truncated before any truth, or corrupted.
    """
    reader = BagReader(path)
    truth_steps, truth = [], []
    ref_steps, ref = [], []
    sample_period_s = 0.0
    counts: Dict[str, int] = {}
    for item in reader.messages():
        counts[item.topic] = counts.get(item.topic, 0) + 1
        message = item.message
        if item.topic == TRUTH:
            truth_steps.append(message.step)
            truth.append((message.theta_x_rad, message.theta_y_rad))
        elif item.topic == REFERENCE:
            sample_period_s = message.step_period_s
            start = message.start_step
            ref_steps.extend(range(start, start + len(message.theta_x_rad)))
            ref.extend(zip(message.theta_x_rad, message.theta_y_rad, strict=True))
    truth_steps = np.asarray(truth_steps, dtype=np.int64)
    ref_steps = np.asarray(ref_steps, dtype=np.int64)
    it, ir = align_by_step(truth_steps, ref_steps)
    truth_arr = np.asarray(truth, dtype=float).reshape(-1, 2)[it]
    ref_arr = np.asarray(ref, dtype=float).reshape(-1, 2)[ir]
    errors = tracking_error_stats(truth_steps[it], truth_arr, ref_arr, sample_period_s,
                                  window_s)
    return RunSummary(str(reader.path), int(len(truth_steps)), float(sample_period_s),
                      tuple(window_s), errors, counts)


def format_summary(summary: RunSummary) -> str:
    """Human-readable summary table."""
    lines = [
        f'recording     {summary.bag}',
        f'steps         {summary.steps} ({summary.steps * summary.sample_period_s:g} s '
        f'simulated at Ts = {summary.sample_period_s:g} s)',
        f'error window  t in [{summary.window_s[0]:g}, {summary.window_s[1]:g}] s '
        '(true tilt - reference)',
    ]
    for axis, stats in summary.errors.items():
        lines.append(f'theta_{axis}       max |e| = {stats.max_abs_urad:8.3f} urad   '
                     f'rms = {stats.rms_urad:8.3f} urad   ({stats.samples} samples)')
    if summary.wall_time_s is not None:
        lines.append(f'wall time     {summary.wall_time_s:.1f} s   real-time factor '
                     f'{summary.real_time_factor:.3f}')
    lines.append('messages      ' + ', '.join(f'{topic} {count}'
                                              for topic, count in sorted(
                                                  summary.topic_counts.items())))
    lines.extend(summary.notes)
    return '\n'.join(lines)

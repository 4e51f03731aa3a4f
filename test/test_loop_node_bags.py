"""PlantSamples' deadline fields in recordings: a real-time run's blocks carry them, and a
recording made before they existed (PlantSamples without ``lateness_ns`` and ``missed``)
still reads, its summary without a deadline section, like a lockstep run's."""

import numpy as np

from pos_analysis.signals import read_signals
from pos_analysis.summary import format_summary, load_run, summarize
from recordings import write_recording

STEPS = 20


def _write(path, old: bool, lateness=None, missed=None):
    """A recording of STEPS steps in one block: tilt θx = 1e-6 k, θy = −θx [rad], the PID's
    drive (1, −1) V."""
    theta = 1e-6 * np.arange(STEPS)[:, None] * [1.0, -1.0]
    return write_recording(path, theta, theta, np.ones((STEPS, 2)) * [1.0, -1.0], source=1,
                           lateness_ns=lateness, missed=missed, old=old, block_steps=STEPS)


def test_if_a_recording_predates_the_deadline_fields_then_it_reads_without_a_deadline(
        tmp_path):
    bag = _write(tmp_path / 'old', old=True)
    signals = read_signals(bag)
    np.testing.assert_array_equal(signals.truth['theta'][:, 0], 1e-6 * np.arange(STEPS))
    assert len(signals.deadline) == 0
    summary = summarize(load_run(bag), (0.0, STEPS * 1e-4))
    assert summary.deadline is None and summary.paced_wall_s is None
    assert 'deadline' not in summary.as_dict() and 'paced_wall_s' not in summary.as_dict()
    assert 'deadline' not in format_summary(summary)


def test_if_a_real_time_run_is_recorded_then_its_deadline_statistics_are_summarized(tmp_path):
    """Lateness 0, 10, …, 190 µs and steps 5-7, 12 missed: p50 95 µs (linear between the
    10th and 11th order statistics), max 190 µs, 4 missed, longest run 3."""
    lateness = 10_000 * np.arange(STEPS)
    missed = np.zeros(STEPS, dtype=bool)
    missed[[5, 6, 7, 12]] = True
    bag = _write(tmp_path / 'new', old=False, lateness=lateness, missed=missed)
    signals = read_signals(bag)
    np.testing.assert_array_equal(signals.deadline['lateness_ns'][:, 0], lateness)
    deadline = summarize(load_run(bag), (0.0, STEPS * 1e-4)).deadline
    assert deadline.steps == STEPS and deadline.missed == 4
    assert deadline.longest_missed_run == 3
    assert deadline.p50_late_us == 95.0 and deadline.max_late_us == 190.0
    assert deadline.p99_late_us == 0.99 * 190.0

"""PlantSamples' deadline fields in recordings: a real-time run's blocks carry them, and a
recording made before they existed (PlantSamples without ``lateness_ns`` and ``missed``)
still reads, its summary without a deadline section, like a lockstep run's."""

import numpy as np

from pos_analysis.signals import read_signals
from pos_analysis.summary import analyse_recording, format_summary, load_run, summarize
from recordings import write_recording

STEPS = 20


def _write(path, old: bool, lateness=None, missed=None, io_latency=None):
    """A recording of STEPS steps in one block: tilt θx = 1e-6 k, θy = −θx [rad], the PID's
    drive (1, −1) V."""
    theta = 1e-6 * np.arange(STEPS)[:, None] * [1.0, -1.0]
    return write_recording(path, theta, theta, np.ones((STEPS, 2)) * [1.0, -1.0], source=1,
                           lateness_ns=lateness, missed=missed, io_latency_ns=io_latency,
                           old=old, block_steps=STEPS)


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


def test_if_the_io_latency_is_recorded_then_its_p50_and_p999_are_summarized(tmp_path):
    """I/O latency 1, 2, …, 20 µs: p50 10.5 µs (between the 10th and 11th), p99.9 19.981 µs
    (19 × 0.999 = 18.981: 98.1 % of the way from the 19th to the 20th), max 20 µs; the same
    read in memory and in blocks; a recording with lateness but no I/O latency (the field
    empty, or a recording made before the field) has none, and its summary no line for
    it."""
    lateness = 10_000 * np.arange(STEPS)
    missed = np.zeros(STEPS, dtype=bool)
    io_latency = 1000 * np.arange(1, STEPS + 1)
    bag = _write(tmp_path / 'io', old=False, lateness=lateness, missed=missed,
                 io_latency=io_latency)
    window = (0.0, STEPS * 1e-4)
    in_memory = summarize(load_run(bag), window)
    streamed, _ = analyse_recording(bag, window, block_rows=7)
    for summary in (in_memory, streamed):
        deadline = summary.deadline
        assert deadline.p50_io_us == 10.5 and deadline.max_io_us == 20.0
        assert abs(deadline.p999_io_us - 19.981) < 1e-12
        assert summary.as_dict()['deadline']['p999_io_us'] == deadline.p999_io_us
        assert 'I/O latency   p50 10.50 us, p99.9 20.0 us, max 20.0 us' in format_summary(
            summary)
    for old in (False, 'io_latency'):     # the field empty, or not in the definition at all
        before = _write(tmp_path / f'before-{old}', old=old, lateness=lateness, missed=missed,
                        io_latency=None if old is False else io_latency)
        for summary in (summarize(load_run(before), window),
                        analyse_recording(before, window, block_rows=7)[0]):
            assert summary.deadline.p50_io_us is None and summary.deadline.steps == STEPS
            assert summary.deadline.p50_late_us == 95.0
            assert 'p50_io_us' not in summary.as_dict()['deadline']
            assert 'I/O latency' not in format_summary(summary)

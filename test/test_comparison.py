"""rerun's verdict (pos_analysis.comparison): where two recordings part, and whether the
machines allow a bit-for-bit claim (ROS-free, on hand-made signals)."""

import numpy as np

from pos_analysis.comparison import Divergence, first_divergence, rerun_verdict
from pos_common.machine import fingerprint_differences, machine_fingerprint


def _signals(steps=10, width=3, seed=0):
    rng = np.random.default_rng(seed)
    rows = np.column_stack([np.arange(steps, dtype=float), rng.standard_normal((steps, width))])
    return {'truth': rows, 'command': rows[:, :2].copy()}


def test_if_the_signals_are_equal_then_there_is_no_divergence_even_with_nans():
    old = _signals()
    old['truth'][4, 2] = np.nan
    new = {name: values.copy() for name, values in old.items()}
    assert first_divergence(old, new) == Divergence(None, '', 10)


def test_if_one_bit_differs_then_the_first_step_and_its_signal_are_named():
    old = _signals()
    new = {name: values.copy() for name, values in old.items()}
    new['truth'][7, 1] = np.nextafter(new['truth'][7, 1], np.inf)
    new['command'][8, 1] += 1.0
    assert first_divergence(old, new) == Divergence(7, 'truth', 10)


def test_if_one_recording_is_shorter_then_they_part_where_it_ends():
    old = _signals()
    new = {name: values[:6].copy() for name, values in old.items()}
    assert first_divergence(old, new).step == 6


def test_if_the_machine_is_the_same_then_a_difference_is_a_failure_and_equality_bit_for_bit():
    here = machine_fingerprint()
    assert {'cpu', 'blas', 'blas_core', 'numpy', 'scipy', 'numba'} <= set(here)
    lines, failed = rerun_verdict(here, here, Divergence(None, '', 40000))
    assert not failed and 'bit for bit (40000 steps' in lines[-1]
    lines, failed = rerun_verdict(here, here, Divergence(1234, 'command', 40000))
    assert failed and 'DIFFER from step 1234 (command)' in lines[-1]


def test_if_the_machine_differs_then_the_verdict_says_from_which_step_it_is_not_comparable():
    here = machine_fingerprint()
    there = dict(here, cpu='Some Other CPU', blas_core='SkylakeX')
    assert fingerprint_differences(there, here) == {
        'blas_core': ('SkylakeX', here['blas_core']), 'cpu': ('Some Other CPU', here['cpu'])}
    lines, failed = rerun_verdict(there, here, Divergence(311, 'truth', 40000))
    assert not failed
    assert "cpu 'Some Other CPU'" in lines[0] and 'not comparable after it' in lines[-1]
    assert 'equal up to step 311' in lines[-1]
    lines, failed = rerun_verdict(there, here, Divergence(None, '', 40000))
    assert not failed and 'bit for bit' in lines[-1]


def test_if_the_code_differs_or_the_recording_names_no_machine_then_a_difference_is_reported():
    """Another version of the suite may give other numbers (its sources' hash is in the
    fingerprint); an old recording without a fingerprint cannot be judged: both report
    where the numbers part, neither fails."""
    here = machine_fingerprint()
    assert len(here['suite_sources']) == 16
    older = dict(here, suite_sources='0' * 16)
    lines, failed = rerun_verdict(older, here, Divergence(5, 'truth', 100))
    assert not failed and 'suite_sources' in lines[0] and 'not comparable after it' in lines[-1]
    lines, failed = rerun_verdict({}, here, Divergence(5, 'truth', 100))
    assert not failed and 'names none' in lines[0] and 'equal up to step 5' in lines[-1]

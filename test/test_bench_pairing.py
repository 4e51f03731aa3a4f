"""``make bench BASE=<commit>``: the core factors of a base and of the work tree, compared in
paired rounds (tools/bench_core.py), ROS-free and without measuring anything: the
measurements are stand-ins with known numbers."""

import importlib.util
import sys

import pytest

from harness import ROOT

sys.path.insert(0, str(ROOT / 'tools'))
_SPEC = importlib.util.spec_from_file_location('bench_core', ROOT / 'tools' / 'bench_core.py')
bench_core = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(bench_core)

NAME = 'core_rt_factor_pid'


def _recorder(calls, side, values):
    values = iter(values)

    def measure():
        calls.append(side)
        return {NAME: next(values)}
    return measure


def test_if_rounds_are_paired_then_the_order_alternates_and_each_round_is_one_pair():
    calls = []
    pairs = bench_core.paired_rounds(_recorder(calls, 'base', [1, 2, 3, 4, 5]),
                                     _recorder(calls, 'work', [10, 20, 30, 40, 50]), 5)
    assert calls == ['base', 'work', 'work', 'base', 'base', 'work', 'work', 'base',
                     'base', 'work']
    assert [(b[NAME], w[NAME]) for b, w in pairs] == [(1, 10), (2, 20), (3, 30), (4, 40),
                                                      (5, 50)]


def test_if_the_machine_drifts_then_the_paired_ratio_is_the_true_one():
    """The machine slows by 40 % over the rounds, the same for both trees within a round
    (a round's two runs are seconds apart): the drift cancels in every round's ratio, and
    the median is the true 0.96."""
    speed = [1.0, 0.9, 0.8, 0.7, 0.6]
    pairs = [({NAME: 200.0 * s}, {NAME: 192.0 * s}) for s in speed]
    assert bench_core.ratios_vs_base(pairs) == {NAME: pytest.approx(0.96, rel=1e-15)}


def test_if_one_round_is_disturbed_then_the_median_of_the_ratios_ignores_it():
    # ratios 0.9, 1.0, 1.1, 5.0 (the base run of that round was slowed down), 0.95
    pairs = [({NAME: 100.0}, {NAME: 90.0}), ({NAME: 100.0}, {NAME: 100.0}),
             ({NAME: 100.0}, {NAME: 110.0}), ({NAME: 20.0}, {NAME: 100.0}),
             ({NAME: 100.0}, {NAME: 95.0})]
    assert bench_core.ratios_vs_base(pairs) == {NAME: pytest.approx(1.0, rel=1e-15)}


def test_if_a_factor_is_missing_on_one_side_then_it_is_not_compared():
    pairs = [({NAME: 100.0, 'core_rt_factor_mvstc': 50.0}, {NAME: 110.0})]
    assert bench_core.ratios_vs_base(pairs) == {NAME: pytest.approx(1.1, rel=1e-15)}
    with pytest.raises(ValueError, match='no rounds'):
        bench_core.ratios_vs_base([])


def test_if_a_tree_prints_its_round_then_the_three_factors_are_read_from_it():
    factors = dict(zip(bench_core.CORE_NAMES, (310.0, 120.5, 99.25), strict=True))
    printed = ('core_startup_s=1.2\nnoise\ncore-round '
               + '{"core_rt_factor_pid": 310.0, "core_rt_factor_mvstc": 120.5, '
               '"core_rt_factor_mvstc_loaded": 99.25}\n')
    seen = []

    def runner(argv):
        seen.append(argv)
        return printed
    assert bench_core.core_round(runner) == factors
    assert seen[0][0] == sys.executable and seen[0][1] == '-c'
    assert "sys.path.insert(0, 'tools')" in seen[0][2]


@pytest.mark.parametrize('printed, problem', [
    ('nothing useful\n', 'printed no core factors'),
    ('core-round {"core_rt_factor_pid": 3.0, "core_rt_factor_mvstc": null, '
     '"core_rt_factor_mvstc_loaded": 1.0}\n', 'gives no core_rt_factor_mvstc'),
])
def test_if_a_tree_gives_no_factor_then_the_error_names_it(printed, problem):
    with pytest.raises(ValueError, match=problem):
        bench_core.core_round(lambda argv: printed)


def test_if_the_round_script_runs_on_a_stand_in_bench_core_then_it_stops_after_the_three(
        tmp_path):
    """The script a round runs, on a tree whose bench_core has another API inside but the
    same core_figures(figure, quick=...) entry: it prints the three factors and never
    reaches what core_figures would measure after them."""
    import subprocess
    (tmp_path / 'tools').mkdir()
    (tmp_path / 'tools' / 'bench_core.py').write_text(
        'def core_figures(figure, quick=False):\n'
        "    figure('core_startup_s', 0.5, 's')\n"
        "    figure('core_rt_factor_pid', 300.0, 'x')\n"
        "    figure('core_rt_factor_mvstc', 150.0, 'x')\n"
        "    figure('core_rt_factor_mvstc_loaded', 140.0, 'x')\n"
        "    raise RuntimeError('measured past the core factors')\n")

    def runner(argv):
        return subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True,
                              check=True, timeout=60).stdout
    assert bench_core.core_round(runner) == {'core_rt_factor_pid': 300.0,
                                             'core_rt_factor_mvstc': 150.0,
                                             'core_rt_factor_mvstc_loaded': 140.0}

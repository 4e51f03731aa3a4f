"""The loop closes (issue 29's acceptance), ROS-free: the shipped chirp on a stage →
``identify``'s fit → MVSTC's circle started from the identified model ≤ 5 µrad, and the PID
tuned on the identified model keeps its margins on the true stage (python-control: Ms ≤ 2,
so gain margin ≥ 6 dB and phase margin ≥ 29°, and the full 2 × 2 loop stable) — on Eq. 27
and on stages that are not Eq. 27.

The stage of each case is the plant's: Eq. 27 with ``path_gain_scale`` /
``path_frequency_scale`` applied; the circle runs the shipped circle_mvstc experiment on it
(13 % Bouc-Wen, the shipped sensor noise) with ``mvstc.model_file`` the identified file. The
many-case version (six stages × seeds 1–5) is long (make test-long); make test runs the
least Eq.-27-like stage on one seed with a shorter PID search."""

from dataclasses import dataclass

import control
import numpy as np
import pytest

from harness import ROOT
from pos_controller.pid import PidGains
from pos_simulation.delay_margin import closed_loop_radius
from pos_simulation.from_model import (LOADED_ACHIEVED_URAD, LOADED_MARGIN, LOADED_START,
                                       identify_stage, tuned_pid_parameters,
                                       worst_circle_urad)
from pos_simulation.pid_design import MAX_PEAK_SENSITIVITY, pid_controller
from pos_stage_model.model import (LOADED_FREQUENCY_HZ, PathScales, eq27_model, loaded_model,
                                   scaled_model)
from pos_stage_model.model_file import ModelPath

TS = 1e-4
CIRCLE_LIMIT_URAD = 5.0

STAGES = {
    'eq27': {},
    'gain_x0.8': {'path_gain_scale': [0.8] * 4},
    'gain_x1.2': {'path_gain_scale': [1.2] * 4},
    'frequency_x0.8': {'path_frequency_scale': [0.8] * 4},
    'frequency_x1.2': {'path_frequency_scale': [1.2] * 4},
    'xx_gain_x1.2_yy_frequency_x0.8': {'path_gain_scale': [1.2, 1.0, 1.0, 1.0],
                                       'path_frequency_scale': [1.0, 1.0, 1.0, 0.8]},
}
"""The plant's overrides of each stage the loop is closed on (the issue's list)."""


def true_stage(overrides) -> 'object':
    """The plant's stage of ``overrides`` [rad/V] (Eq. 27 with its factors)."""
    scales = PathScales(tuple(overrides.get('path_gain_scale', [1.0] * 4)),
                        tuple(overrides.get('path_frequency_scale', [1.0] * 4)))
    return scaled_model(eq27_model(), scales)


@dataclass(frozen=True)
class Closed:
    """One case: MVSTC's circle (max |e| over both axes, t in [1, 4] s [µrad]); the PID
    tuned on the identified model, on the true stage, per axis: Ms, the gain margins up and
    down [dB] (the loop's gain may rise by the first, or fall by the second, before it is
    unstable: a lightly damped mode below the crossover makes the loop conditionally stable,
    with a margin down), the phase margin [deg]; the 2 × 2 loop's pole radius."""

    circle_urad: float
    peak_sensitivity: tuple
    gain_margin_up_db: tuple
    gain_margin_down_db: tuple
    phase_margin_deg: tuple
    pole_radius: float


def true_margins(gains, overrides):
    """Each axis's (Ms, gain margin up [dB], gain margin down [dB], phase margin [deg]) of
    ``gains`` on the true stage's diagonal paths, by python-control (its own ZOH of the
    continuous path, its own margins, every crossing), and the full loop's pole radius."""
    stage = true_stage(overrides)
    controller = pid_controller(*gains, TS)
    grid = np.linspace(0.1, 0.5 / TS, 20000) * 2 * np.pi
    figures = []
    for axis, path_name in enumerate(('xx', 'yy')):
        path = stage.paths[path_name]
        plant = control.sample_system(control.tf([path.gain], [1.0, path.a1, path.a0]), TS,
                                      method='zoh')
        loop = control.ss2tf(controller[axis, axis]) * plant
        response = loop(np.exp(1j * grid * TS))
        gms, pms, *_ = control.stability_margins(loop, returnall=True)
        up = min((g for g in gms if g > 1.0), default=np.inf)
        down = max((g for g in gms if g < 1.0), default=0.0)
        figures.append((float(np.max(np.abs(1.0 / (1.0 + response)))),
                        float(20 * np.log10(up)), float(-20 * np.log10(down)) if down > 0
                        else np.inf, float(np.min(np.abs(pms)))))
    return figures, closed_loop_radius(controller, TS, 0.0, stage)


def close_the_loop(overrides, seed, directory, search) -> Closed:
    """Chirp, identify, circle, tune and check one stage (module docstring)."""
    path = directory / f'stage_{seed}.yaml'
    model = identify_stage(ROOT, overrides, seed, path)
    worst, runs = worst_circle_urad(ROOT, 'circle_mvstc', overrides,
                                    {'mvstc.model_file': str(path)}, [seed], (1.0, 4.0))
    assert all(trip is None for _, _, trip in runs)
    values = tuned_pid_parameters(model, TS, **search)
    gains = [PidGains.from_values(values, axis) for axis in 'xy']
    figures, radius = true_margins(gains, overrides)
    return Closed(worst, *(tuple(f[i] for f in figures) for i in range(4)), radius)


def check(case: Closed, where: str) -> None:
    """The limits: the circle; Ms ≤ 2, so every crossing of the negative real axis at least
    0.5 from −1: the gain may rise by 2 (6 dB) or fall to 2/3 (3.5 dB), and the phase margin
    ≥ 2 asin(1 / (2 Ms)) = 28.96°; the 2 × 2 loop stable."""
    assert case.circle_urad <= CIRCLE_LIMIT_URAD, (where, case)
    assert max(case.peak_sensitivity) <= MAX_PEAK_SENSITIVITY, (where, case)
    assert min(case.gain_margin_up_db) >= 20 * np.log10(2.0), (where, case)
    assert min(case.gain_margin_down_db) >= -20 * np.log10(2.0 / 3.0), (where, case)
    assert min(case.phase_margin_deg) >= 28.9, (where, case)
    assert case.pole_radius < 1.0, (where, case)


def test_if_the_stage_is_not_eq27_then_chirp_identify_and_the_model_close_the_loop(tmp_path):
    """The least Eq.-27-like stage of the list (x 20 % stiffer in gain, y's mode 20 % lower),
    seed 1; the PID search shorter than make tune-pid's (the margins are the claim, not the
    optimum). Achieved: circle 3.69 µrad; on the true stage Ms 1.972 / 1.919, gain margin up
    11.6 / 9.2 dB, phase margin 29.6 / 37.6°, the 2 × 2 loop's pole radius 0.9960."""
    check(close_the_loop(STAGES['xx_gain_x1.2_yy_frequency_x0.8'], 1, tmp_path,
                         dict(maxiter=30, popsize=10)), 'xx_gain_x1.2_yy_frequency_x0.8')


@pytest.mark.long
def test_if_any_listed_stage_is_identified_on_seeds_1_to_5_then_the_loop_closes(tmp_path):
    """Every stage of ``STAGES`` on seeds 1–5 (30 cases, about 15 s each): the worst case of
    each figure is printed (pytest -s) and held to the limits."""
    cases = {}
    for name, overrides in STAGES.items():
        for seed in range(1, 6):
            cases[name, seed] = close_the_loop(overrides, seed, tmp_path,
                                               dict(maxiter=60, popsize=15))
    worst_circle = max(cases, key=lambda k: cases[k].circle_urad)
    worst_ms = max(cases, key=lambda k: max(cases[k].peak_sensitivity))
    print(f'\nworst circle {cases[worst_circle].circle_urad:.2f} urad at {worst_circle}; '
          f'worst Ms {max(cases[worst_ms].peak_sensitivity):.4f} at {worst_ms}; smallest '
          f'gain margin up {min(min(c.gain_margin_up_db) for c in cases.values()):.2f} dB, '
          f'down {min(min(c.gain_margin_down_db) for c in cases.values()):.2f} dB; smallest '
          f'phase margin {min(min(c.phase_margin_deg) for c in cases.values()):.1f} deg; '
          f'largest 2x2 pole radius {max(c.pole_radius for c in cases.values()):.6f}')
    for name, seed in cases:
        print(name, seed, cases[name, seed])
    for key, case in cases.items():
        check(case, key)


@pytest.mark.long
@pytest.mark.parametrize('hysteresis', ['bouc_wen', 'prandtl_ishlinskii'])
def test_if_the_loaded_stage_is_identified_then_mvstc_started_from_it_holds_the_circle(
        tmp_path, hysteresis):
    """The chirp with the antenna mounted identifies the 87 Hz stage (direct paths within
    1 % in gain and frequency, 5 % in damping, of the loaded Eq. 27); MVSTC started from that
    model (:data:`~pos_simulation.from_model.LOADED_START`) holds the loaded circle within
    1.15 x what MVSTC adapting from the unloaded model achieves, over seeds 1-10, without a
    switch. Achieved: 2.58 (Bouc-Wen), 3.08 urad (Prandtl-Ishlinskii)."""
    path = tmp_path / 'loaded.yaml'
    model = identify_stage(ROOT, {'antenna_load_at_s': 0.0, 'hysteresis_model': 'none'}, 1,
                           path)
    assert model.antenna_mounted
    true = loaded_model(eq27_model(1.0), LOADED_FREQUENCY_HZ)
    for name in ('xx', 'yy'):
        want = ModelPath.from_path(true.paths[name])
        got = model.paths[name]
        assert got.dc_gain_urad_per_v == pytest.approx(want.dc_gain_urad_per_v, rel=0.01)
        assert got.natural_frequency_hz == pytest.approx(want.natural_frequency_hz, rel=0.01)
        assert got.damping_ratio == pytest.approx(want.damping_ratio, rel=0.05)
    worst, runs = worst_circle_urad(ROOT, 'circle_mvstc_loaded', {'hysteresis_model': hysteresis},
                                    {**LOADED_START, 'mvstc.loaded_model_file': str(path)},
                                    range(1, 11), (2.0, 4.0))
    assert all(events == [] and trip is None for _, events, trip in runs), runs
    assert worst <= LOADED_MARGIN * LOADED_ACHIEVED_URAD[hysteresis], worst

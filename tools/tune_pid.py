"""Find the shipped PID gains: ``make tune-pid`` (how config/controller_pid.yaml was made).

    python tools/tune_pid.py                          # no delay, no notch (the honest PID)
    python tools/tune_pid.py --delay-us 100 --notch   # margins kept for 0 ... 100 us of delay
    python tools/tune_pid.py --model runs/stage.yaml  # on an identified stage (make tune-pid
                                                      # MODEL=runs/stage.yaml), not Eq. 27

For each axis, the gains with the largest loop gain at the circle's 1 Hz under peak
sensitivity Ms ≤ 2 (gain margin ≥ 6 dB, phase margin ≥ 29°) on a dense grid up to Nyquist
and every closed-loop pole inside the unit circle — with ``--delay-us D``, at every extra
drive delay of [0, D] (Ms every 5 µs, the poles every 1 µs of it; a loop can be stable at
both ends and not between) — found by a global search over Kp ≥ 0, Ki, Kd and τ ≥ 0, and
with ``--notch`` the output notch's frequency and dampings
(``pos_simulation.pid_design.tune_axis``: differential evolution, seeded); then the full
2×2 loop (coupling included) checked stable, and its delay margin computed
(``pos_simulation.delay_margin.delay_margin_s``, 1 µs steps). With ``--model FILE`` the
stage is that stage-model file's (``identify``'s output, :mod:`pos_stage_model.model_file`;
its delays are not part of it: give them as ``--delay-us``), for the search, the checks and
the shipped gains' figures alike. Prints the optimum, the gains
config/controller_pid.yaml ships (the optimum rounded to three significant digits, P and τ
at the zero the search drives them to) with their figures, and what the paper's printed
gains give in these units. Writes nothing. About three minutes without a delay; about six
per axis with ``--delay-us 100 --notch`` (differential evolution with population 15, 120
generations).

The search's optimum is the largest loop gain, not the smallest circle error: on the stage
with sensor noise and hysteresis the notched optimum (|L(1 Hz)| 12,700 on x) tracks the
circle worse (about 10 µrad) than the shipped PID; docs/latency.md shows the trade-off
(``tools/delay_margins.py --pid``) and its knee.
"""

import argparse
from pathlib import Path

import sys

from pos_common.param_spec import params_file_values
from pos_controller.parameters import NODE_NAME, PARAMETERS
from pos_controller.pid import PidGains
from pos_simulation.delay_margin import closed_loop_radius, delay_margin_s
from pos_simulation.pid_design import (axis_delay_margin_s, loop_figures, paper_gains,
                                       pid_controller, tune_axis)
from pos_stage_model.errors import StageModelError
from pos_stage_model.model_file import nominal_stage

ROOT = Path(__file__).resolve().parents[1]
TS = 1e-4


def _line(name: str, gains: PidGains, path, delay_s: float) -> str:
    f = loop_figures(gains, path, TS, delay_s=delay_s)
    notch = (f' notch_frequency_hz={gains.notch_frequency_hz:.4g} notch_zero_damping='
             f'{gains.notch_zero_damping:.3g} notch_pole_damping='
             f'{gains.notch_pole_damping:.3g}' if gains.notch_frequency_hz > 0 else '')
    over = f' over 0..{delay_s * 1e6:g} us of delay' if delay_s > 0 else ''
    return (f'  {name}: kp_v_per_rad={gains.kp_v_per_rad:.4g} ki_v_per_rad_s='
            f'{gains.ki_v_per_rad_s:.4g} kd_v_s_per_rad={gains.kd_v_s_per_rad:.4g} '
            f'derivative_filter_s={gains.derivative_filter_s:.3g}{notch}\n'
            f'      |L(1 Hz)| = {f.loop_gain_at_circle:.1f}  Ms = {f.peak_sensitivity:.4f}  '
            f'closed-loop pole radius = {f.pole_radius:.6f}{over}  '
            f"{'feasible' if f.feasible else 'NOT feasible'}; predicted circle error "
            f'about {600.0 / (1.0 + f.loop_gain_at_circle):.2f} urad; the axis\' delay '
            f'margin {axis_delay_margin_s(gains, path, TS) * 1e6:.1f} us')


def _coupled(gains_x: PidGains, gains_y: PidGains, stage) -> str:
    controller = pid_controller(gains_x, gains_y, TS)
    margin = delay_margin_s(controller, TS, max_delay_s=1e-3, resolution_s=1e-6,
                            model=stage).margin_s
    return (f'  full 2x2 loop (coupling included) pole radius: '
            f'{closed_loop_radius(controller, TS, 0.0, stage):.6f}; delay margin '
            f'{margin * 1e6:.1f} us')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--delay-us', type=float, default=0.0,
                        help='keep the margins for every extra drive delay up to this [us]')
    parser.add_argument('--notch', action='store_true', help="search the output notch too")
    parser.add_argument('--model', default='', metavar='FILE',
                        help="the stage-model file to tune on (default '': Eq. 27)")
    args = parser.parse_args(argv)
    if not 0.0 <= args.delay_us <= 1000.0:
        parser.error(f'--delay-us = {args.delay_us!r}: must be in [0, 1000] us')
    delay_s = args.delay_us * 1e-6
    try:
        # The search's paths in µrad/V (Eq. 27's units), the 2x2 checks' stage in rad/V.
        micro = nominal_stage(args.model, 1.0, parameter='--model')
        stage = nominal_stage(args.model, parameter='--model')
    except StageModelError as error:
        print(f'tune_pid: {error}', file=sys.stderr)
        return 2
    path_x, path_y = micro.paths['xx'], micro.paths['yy']
    if args.model:
        print(f'stage: {args.model}')
    print('global search (largest |L(1 Hz)| with Ms <= 2 and a stable loop'
          + (f' for every delay up to {args.delay_us:g} us' if delay_s else '')
          + (', with a notch' if args.notch else '') + '):')
    found = []
    for name, path in (('x', path_x), ('y', path_y)):
        # Seven dimensions with the notch: a smaller population, fewer generations.
        search = dict(maxiter=120, popsize=15) if args.notch else {}
        gains, _ = tune_axis(path, TS, delay_s=delay_s, notch=args.notch, **search)
        found.append(gains)
        print(_line(name, gains, path, delay_s), flush=True)
    print(_coupled(*found, stage))
    values = params_file_values(ROOT / 'config' / 'controller_pid.yaml', NODE_NAME, PARAMETERS)
    shipped = {axis: PidGains.from_values(values, axis) for axis in 'xy'}
    print('shipped (config/controller_pid.yaml):')
    for name, path in (('x', path_x), ('y', path_y)):
        print(_line(name, shipped[name], path, delay_s))
    print(_coupled(shipped['x'], shipped['y'], stage))
    print("the paper's printed gains (P 0.051, I 20.56, D 1e-5), read with the error in urad "
          '(x 1e6 in V/rad):')
    for name, path in (('x', path_x), ('y', path_y)):
        print(_line(name, paper_gains(), path, 0.0))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

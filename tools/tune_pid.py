"""Find the shipped PID gains: ``make tune-pid`` (how config/controller_pid.yaml was made).

For each axis, the gains with the largest loop gain at the circle's 1 Hz under peak
sensitivity Ms ≤ 2 (gain margin ≥ 6 dB, phase margin ≥ 29°) on a dense grid up to Nyquist
and every closed-loop pole inside the unit circle, found by a global search over Kp ≥ 0,
Ki, Kd and τ ≥ 0 (``pos_simulation.pid_design.tune_axis``: differential evolution, seeded);
then the full 2×2 loop (coupling included) checked stable. Prints the optimum, the gains
config/controller_pid.yaml ships (the optimum rounded to three significant digits, P and τ
at the zero the search drives them to) with their figures, and what the paper's printed
gains give in these units. Writes nothing. About three minutes.
"""

from pathlib import Path

from pos_common.param_spec import params_file_values
from pos_controller.parameters import NODE_NAME, PARAMETERS
from pos_controller.pid import PidGains
from pos_simulation.pid_design import (coupled_pole_radius, loop_figures, paper_gains, paths,
                                       tune_axis)

ROOT = Path(__file__).resolve().parents[1]
TS = 1e-4


def _line(name: str, gains: PidGains, path) -> str:
    f = loop_figures(gains, path, TS)
    return (f'  {name}: kp_v_per_rad={gains.kp_v_per_rad:.4g} ki_v_per_rad_s='
            f'{gains.ki_v_per_rad_s:.4g} kd_v_s_per_rad={gains.kd_v_s_per_rad:.4g} '
            f'derivative_filter_s={gains.derivative_filter_s:.3g}\n'
            f'      |L(1 Hz)| = {f.loop_gain_at_circle:.1f}  Ms = {f.peak_sensitivity:.4f}  '
            f'closed-loop pole radius = {f.pole_radius:.6f}  '
            f"{'feasible' if f.feasible else 'NOT feasible'}; predicted circle error "
            f'about {600.0 / (1.0 + f.loop_gain_at_circle):.2f} urad')


def main() -> int:
    path_x, path_y = paths()
    print('global search (largest |L(1 Hz)| with Ms <= 2 and a stable loop):')
    for name, path in (('x', path_x), ('y', path_y)):
        gains, _ = tune_axis(path, TS)
        print(_line(name, gains, path))
    values = params_file_values(ROOT / 'config' / 'controller_pid.yaml', NODE_NAME, PARAMETERS)
    shipped = {axis: PidGains.from_values(values, axis) for axis in 'xy'}
    print('shipped (config/controller_pid.yaml):')
    for name, path in (('x', path_x), ('y', path_y)):
        print(_line(name, shipped[name], path))
    print(f'  full 2x2 loop (coupling included) pole radius: '
          f"{coupled_pole_radius(shipped['x'], shipped['y'], TS):.6f}")
    print("the paper's printed gains (P 0.051, I 20.56, D 1e-5), read with the error in urad "
          '(x 1e6 in V/rad):')
    for name, path in (('x', path_x), ('y', path_y)):
        print(_line(name, paper_gains(), path))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

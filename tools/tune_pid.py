"""Tune the shipped PID gains on the exact discrete plant (how config/controller_pid.yaml was made).

Method, per axis (the cross paths are 1.2-1.5 % and are left to the loop, as in the paper):
1. The discrete loop L(z) = C(z) G(z) with G the exact ZOH of Eq. 27 (diagonal path) and
   C(z) the discrete PID of pos_controller.pid (derivative on measurement, which has the same
   loop gain as on the error).
2. Robustness constraints, checked on a dense frequency grid up to Nyquist:
   peak sensitivity Ms = max |1/(1+L)| <= 2 (which guarantees gain margin >= 6 dB and phase
   margin >= 29 deg) and every closed-loop pole inside |z| < 1; the full 2x2 loop (both
   axes, coupling included) is checked for the shipped gains.
3. Among the gains meeting them, on a grid normalised by each path (kp K, kd K wn, ki K), the
   one with the largest loop gain |L| at 1 Hz (the circle's frequency), i.e. the smallest
   circle tracking error, about 600 urad / |L(1 Hz)|. Derivative filter tau = 2 Ts.

Prints the optimum and the shipped (rounded) gains with Ms, the closed-loop pole radius and
|L(1 Hz)| for each axis. Run: make tune-pid (about half a minute).
"""

import itertools
from pathlib import Path

import numpy as np

from pos_common.param_spec import params_file_values
from pos_controller.parameters import NODE_NAME, PARAMETERS
from pos_controller.pid import PidGains
from pos_stage_model.model import discretize, eq27_model, path_zoh_coefficients
from pos_stage_model.response import path_response

ROOT = Path(__file__).resolve().parents[1]

TS = 1e-4
TAU = 2 * TS
FREQ = np.concatenate([np.logspace(-1, np.log10(0.5 / TS), 20000)])
Z = np.exp(1j * 2 * np.pi * FREQ * TS)


def plant_response(path):
    return path_response(path, FREQ, TS)


def pid_response(kp, ki, kd, z=Z):
    alpha = TAU / (TAU + TS)
    zi = 1 / z
    integral = ki * TS / (1 - zi)
    derivative = kd * (1 - alpha) * (1 - zi) / TS / (1 - alpha * zi)
    return kp + integral + derivative


def peak_sensitivity(loop):
    """max |1 / (1 + L)| over the grid; with a stable loop, Ms <= 2 guarantees
    gain margin >= 6 dB and phase margin >= 29 deg."""
    return float(np.max(np.abs(1 / (1 + loop))))


def closed_loop_stable(gains_x, gains_y):
    """Spectral radius of the full 2x2 discrete loop (both PIDs, all four paths) < 1."""
    model = discretize(eq27_model(), TS)
    n = 8
    alpha = TAU / (TAU + TS)
    # controller states per axis: integral I, derivative D, previous y
    size = n + 6
    a_cl = np.zeros((size, size))
    # u = kp (r - y) + I + ki Ts (r - y) + D_new ; with r = 0 for stability
    rows = []
    for axis, (kp, ki, kd) in enumerate((gains_x, gains_y)):
        c = model.c[axis]
        iI, iD, iP = n + 3 * axis, n + 3 * axis + 1, n + 3 * axis + 2
        # y(k) = c x(k)
        # D_new = alpha D - kd (1 - alpha)/Ts (y - yprev)
        d_new = np.zeros(size)
        d_new[iD] = alpha
        d_new[:n] += -kd * (1 - alpha) / TS * c
        d_new[iP] += kd * (1 - alpha) / TS
        i_new = np.zeros(size)
        i_new[iI] = 1.0
        i_new[:n] += -ki * TS * c
        u = -kp * np.concatenate([c, np.zeros(6)]) + i_new + d_new
        rows.append((iI, iD, iP, i_new, d_new, c, u))
    u_rows = np.array([r[6] for r in rows])
    a_cl[:n] = np.hstack([model.ad, np.zeros((n, 6))]) + model.bd @ u_rows
    for iI, iD, iP, i_new, d_new, c, _ in rows:
        a_cl[iI] = i_new
        a_cl[iD] = d_new
        a_cl[iP, :n] = c
    return np.max(np.abs(np.linalg.eigvals(a_cl)))


def best_gains(path):
    g = plant_response(path)
    dc = path.dc_gain
    w = np.sqrt(path.a0)
    best = None
    for kd_n, kp_n, ki_n in itertools.product(np.linspace(0, 1.0, 21),
                                              np.linspace(0, 1.0, 21),
                                              np.logspace(1, 3, 41)):
        # normalised by the path: kd in 1/(K w), kp in 1/K, ki in 1/(K s)
        kd, kp, ki = kd_n / (dc * w), kp_n / dc, ki_n / dc
        loop = pid_response(kp, ki, kd) * g
        if peak_sensitivity(loop) > 2 or siso_radius(path, kp, ki, kd) >= 1:
            continue
        l1 = abs(pid_response(kp, ki, kd, np.exp(1j * 2 * np.pi * TS))
                 * plant_response_at(path, 1.0))
        if best is None or l1 > best[0]:
            best = (l1, kp, ki, kd)
    return best


def siso_radius(path, kp, ki, kd):
    """Largest closed-loop pole modulus of one axis (polynomials in z^-1, ascending)."""
    P = np.polynomial.polynomial
    b, a = path_zoh_coefficients(path, TS)
    alpha = TAU / (TAU + TS)
    diff, lag = [1.0, -1.0], [1.0, -alpha]
    num_c = P.polyadd(P.polyadd(kp * P.polymul(diff, lag), ki * TS * np.array(lag)),
                      kd * (1 - alpha) / TS * P.polymul(diff, diff))
    den_c = P.polymul(diff, lag)
    char = P.polyadd(P.polymul(den_c, a), P.polymul(num_c, [0.0, b[0], b[1]]))
    roots_w = P.polyroots(char)
    return float(np.max(1 / np.abs(roots_w)))


def plant_response_at(path, f):
    return path_response(path, f, TS)


def report(name, path, kp, ki, kd):
    loop = pid_response(kp, ki, kd) * plant_response(path)
    loop_1hz = pid_response(kp, ki, kd, np.exp(2j * np.pi * TS)) * plant_response_at(path, 1.0)
    print(f'  {name}: kp_v_per_rad={kp:.6g} ki_v_per_rad_s={ki:.6g} kd_v_s_per_rad={kd:.6g} '
          f'derivative_filter_s={TAU:g}')
    print(f'      Ms={peak_sensitivity(loop):.3f}  '
          f'pole radius={siso_radius(path, kp, ki, kd):.6f}  |L(1 Hz)|={abs(loop_1hz):.2f}')


if __name__ == '__main__':
    paths = eq27_model().paths
    print('search optimum (largest |L| at 1 Hz with Ms <= 2 and a stable loop):')
    for name in ('xx', 'yy'):
        _, kp, ki, kd = best_gains(paths[name])
        report(name, paths[name], kp, ki, kd)
    values = params_file_values(ROOT / 'config' / 'controller_pid.yaml', NODE_NAME, PARAMETERS)
    shipped = {axis: PidGains.from_values(values, axis) for axis in 'xy'}
    gains = {axis: (g.kp_v_per_rad, g.ki_v_per_rad_s, g.kd_v_s_per_rad)
             for axis, g in shipped.items()}
    print('shipped (config/controller_pid.yaml):')
    for name, axis in (('xx', 'x'), ('yy', 'y')):
        report(name, paths[name], *gains[axis])
    print(f'full 2x2 loop (coupling included) pole radius: '
          f'{closed_loop_stable(gains["x"], gains["y"]):.6f}')

"""The lockstep loop without ROS, compiled: plant and law kernels in one numba loop.

Step k as the nodes do it: the plant shows step k, the law answers u(k) aiming at r(k+1),
the plant applies u(k). One function per kind of law, so that nothing is dispatched per
step in Python; the plant is a :class:`pos_plant_sim.kernels.PlantState` with the noise of
the whole run reserved (:meth:`pos_plant_sim.plant.StagePlant.reserve`).
"""

import numpy as np
from numba import njit

from pos_controller.kernels import pid_update, supervised_update
from pos_plant_sim.kernels import plant_advance

__all__ = ['run_pid', 'run_supervised', 'run_open_loop']


@njit(cache=True, error_model='numpy')
def _record(out, k, truth, measured):
    o = out[0]
    truth[k, 0], truth[k, 1] = o.theta[0], o.theta[1]
    measured[k, 0], measured[k, 1] = o.measured[0], o.measured[1]


@njit(cache=True, error_model='numpy')
def run_pid(steps, reference, pid_state, pid_gains, ts, limit, truth, measured, u_out,
            plant):
    """``steps`` steps of the PID on the plant; truth, measured, u_out (steps, 2)."""
    u = np.empty(2)
    saturated = np.zeros(2, dtype=np.bool_)
    terms = np.empty(6)
    for k in range(steps):
        _record(plant.out, k, truth, measured)
        pid_update(pid_state, pid_gains, ts, limit, reference[k + 1], measured[k], u,
                   saturated, terms, 0)
        u_out[k, 0], u_out[k, 1] = u[0], u[1]
        plant_advance(u[0], u[1], plant)


@njit(cache=True, error_model='numpy')
def run_open_loop(steps, reference, gains, limit, truth, measured, u_out,
                  plant):
    """``steps`` steps of u = clip(K r(k+1)) on the plant."""
    for k in range(steps):
        _record(plant.out, k, truth, measured)
        for axis in range(2):
            u_out[k, axis] = min(max(gains[axis] * reference[k + 1, axis], -limit), limit)
        plant_advance(u_out[k, 0], u_out[k, 1], plant)


@njit(cache=True, error_model='numpy')
def run_supervised(start, steps, reference, truth, measured, u_out, reports, theta,
                   covariance, drift, max_diagonal, y_history, yhat_history, u_history,
                   b0_initial, fixed_weight, observer, switching, law_p, law_ints,
                   prediction_error, pid_state, pid_gains, ts, handback, last_u, safe_u,
                   safe_theta, history, work, updated, before, small, saturated_pid,
                   plant):
    """Steps ``start`` … ``steps`` − 1 of MVSTC under its guard on the plant; reports
    (steps, 5) holds the guard's (reason, value) of each step (0 when it did not trip) and
    MVSTC's model switches (see :func:`~pos_controller.kernels.supervised_update`). Returns
    early, after the step at which the guard tripped, with the next step's index (the
    caller decides the hand-over, then goes on); ``steps`` when it ran to the end. The law's
    arrays are CompiledSupervised.kernel_arguments(), the plant a PlantState."""
    u = np.empty(2)
    saturated = np.zeros(2, dtype=np.bool_)
    terms = np.empty(10)
    report = np.zeros(5)
    for k in range(start, steps):
        _record(plant.out, k, truth, measured)
        supervised_update(reference[k + 1], measured[k], u, saturated, terms, report, theta,
                          covariance, drift, max_diagonal, y_history, yhat_history,
                          u_history, b0_initial, fixed_weight, observer, switching, law_p,
                          law_ints, prediction_error, pid_state, pid_gains, ts, handback,
                          last_u, safe_u, safe_theta, history, work, updated, before, small,
                          saturated_pid)
        for i in range(5):
            reports[k, i] = report[i]
        u_out[k, 0], u_out[k, 1] = u[0], u[1]
        plant_advance(u[0], u[1], plant)
        if report[0] != 0.0:
            return k + 1
    return steps

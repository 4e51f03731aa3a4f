"""The lockstep loop without ROS, compiled: plant and law kernels in one numba loop.

Step k as the nodes do it: the plant shows step k, the law answers u(k) aiming at r(k+1),
the plant applies u(k). One function per kind of law, so that nothing is dispatched per
step in Python; a law's state is its own (``law.state``: :class:`~pos_controller.pid.PidState`,
:class:`~pos_controller.supervisor.SupervisedState`), stepped by its ``law_step``; the plant
is a :class:`pos_plant_sim.kernels.PlantState` with the noise of the whole run reserved
(:meth:`pos_plant_sim.plant.StagePlant.reserve`). Every loop runs with the GIL released.

Every loop applies the safety step (:func:`pos_controller.safety.safety_advance`) after the law
and before the plant: the stage gets the law's drive bit for bit until it trips, then the
safe ramp; the loop returns after the step at which the ramp reached 0 V, with the steps
done.

The loops themselves are compiled without numba's reference counting (``_nrt=False``; they
allocate nothing: their few buffers come from the entry that calls them). With it, every
array or view that the inlined steps keep across a branch or a loop costs an
``NRT_incref``/``NRT_decref`` call pair per step that LLVM cannot remove (the supervised
loop's machine code had about a thousand indirect calls, nearly all of them those); the
arrays are the caller's and outlive the call, so counting their references buys nothing.
"""

import numpy as np
from numba import njit

from pos_controller import pid, supervisor
from pos_controller.safety import safety_advance
from pos_plant_sim.kernels import plant_advance

__all__ = ['run_pid', 'run_supervised', 'run_open_loop', 'record_step', 'drive_step']


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def record_step(out, k, truth, measured):
    """Step k's true and measured tilt [rad] from the plant's outputs into row k."""
    o = out[0]
    truth[k, 0], truth[k, 1] = o.theta[0], o.theta[1]
    measured[k, 0], measured[k, 1] = o.measured[0], o.measured[1]


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def drive_step(k, measured, u, safety, applied, u_out, plant):
    """The law's drive u [V] of step k through the safety step to the plant (the drive
    applied into ``applied`` and ``u_out[k]``); whether the safe ramp is done (the loop ends
    there). On scalars (:func:`~pos_controller.safety.safety_advance`): no view per step."""
    _, done, u_x, u_y = safety_advance(measured[k, 0], measured[k, 1], u[0], u[1], safety)
    applied[0], applied[1] = u_x, u_y
    u_out[k, 0], u_out[k, 1] = u_x, u_y
    plant_advance(u_x, u_y, plant)
    return done


LOOP_OPTIONS = dict(cache=True, nogil=True, error_model='numpy', _nrt=False)
"""The loops' compile options: no reference counting (module docstring); the paced loops'
(:mod:`pos_realtime.loop`) too."""


@njit(cache=True, nogil=True, error_model='numpy')
def run_pid(steps, reference, law_state, truth, measured, u_out, plant, safety):
    """``steps`` steps of the PID on the plant; truth, measured, u_out (steps, 2) (u_out
    the drive applied). Returns the steps done (fewer once the safe ramp is done)."""
    return _pid_loop(steps, reference, law_state, truth, measured, u_out, plant, safety,
                     np.empty(2), np.empty(2), np.zeros(2, dtype=np.bool_), np.empty(6))


@njit(**LOOP_OPTIONS)
def _pid_loop(steps, reference, law_state, truth, measured, u_out, plant, safety, u, applied,
              saturated, terms):
    for k in range(steps):
        record_step(plant.out, k, truth, measured)
        pid.law_step(reference[k + 1], measured[k], law_state, u, saturated, terms)
        if drive_step(k, measured, u, safety, applied, u_out, plant):
            return k + 1
    return steps


@njit(cache=True, nogil=True, error_model='numpy')
def run_open_loop(steps, reference, gains, limit, truth, measured, u_out,
                  plant, safety):
    """``steps`` steps of u = clip(K r(k+1)) on the plant. Returns the steps done."""
    return _open_loop(steps, reference, gains, limit, truth, measured, u_out, plant, safety,
                      np.empty(2), np.empty(2))


@njit(**LOOP_OPTIONS)
def _open_loop(steps, reference, gains, limit, truth, measured, u_out, plant, safety, u,
               applied):
    for k in range(steps):
        record_step(plant.out, k, truth, measured)
        for axis in range(2):
            u[axis] = min(max(gains[axis] * reference[k + 1, axis], -limit), limit)
        if drive_step(k, measured, u, safety, applied, u_out, plant):
            return k + 1
    return steps


@njit(cache=True, nogil=True, error_model='numpy')
def run_supervised(start, steps, reference, truth, measured, u_out, law_state, plant,
                   safety):
    """Steps ``start`` … ``steps`` − 1 of MVSTC under its guard on the plant. Returns early,
    after a step at which the guard tripped or MVSTC switched models (``law_state.counts``
    says which), or the safe ramp is done (``safety.status``), with the next step's index
    (the caller reports it and decides the hand-over, then goes on); ``steps`` when it ran
    to the end."""
    return _supervised_loop(start, steps, reference, truth, measured, u_out, law_state, plant,
                            safety, np.empty(2), np.empty(2), np.zeros(2, dtype=np.bool_),
                            np.empty(10))


@njit(**LOOP_OPTIONS)
def _supervised_loop(start, steps, reference, truth, measured, u_out, law_state, plant, safety,
                     u, applied, saturated, terms):
    counts = law_state.counts[0]
    for k in range(start, steps):
        record_step(plant.out, k, truth, measured)
        supervisor.law_step(reference[k + 1], measured[k], law_state, u, saturated, terms)
        ramp_done = drive_step(k, measured, u, safety, applied, u_out, plant)
        if counts.trip_reason != 0 or counts.switched or ramp_done:
            return k + 1
    return steps

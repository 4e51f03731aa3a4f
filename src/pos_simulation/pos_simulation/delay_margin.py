"""Delay margin of a loop on the stage: the largest extra pure delay it stays stable with.

Definition. The nominal loop reads θ(k), computes u(k) and applies it over [k·Ts, (k+1)·Ts)
(:mod:`pos_simulation.simulation`). An extra delay D = n·Ts + τ (n whole periods, τ ∈ [0, Ts))
between the command and the stage's input — the real loop's I/O latency, the plant's
``drive_delay_s`` — makes the stage's input u(k − n − 1) on [0, τ) and u(k − n) on [τ, Ts)
of step k. Discretised exactly for the held input
(:func:`pos_stage_model.model.discretize` with ``input_delay_s`` = τ, then n unit delays on
each input), the loop is a discrete LTI system for every D, so stability at D is a
spectral radius below 1 (python-control's ``feedback`` and ``poles``). The **delay margin**
is the smallest D > 0 at which the closed loop is not stable — so every smaller extra delay
keeps it stable — found by a scan in steps of ``resolution_s`` and refined by bisection.
(Between whole periods the radius moves continuously with τ; across a whole period the
exact discretisation joins up: τ → Ts is n + 1 periods and τ = 0.)

The controller is any discrete LTI system from the measured tilt error to u (python-control,
period Ts): the PID of :func:`pos_simulation.pid_design.pid_controller`, or MVSTC with its
estimator frozen (:func:`frozen_mvstc_controller`: the law's own compiled step, which is
linear in its histories and the measurement once Θ stops moving, read off column by column).
The plant is the full 2 × 2 Eq. 27 (cross paths included), in rad/V, or another continuous
model (the loaded stage).
"""

from dataclasses import dataclass
from typing import Optional

import control
import numpy as np

from pos_controller.law import live_parameters
from pos_controller.mvstc import mvstc_begin, mvstc_finish
from pos_controller.supervisor import SupervisedController
from pos_stage_model.model import ContinuousStageModel, discretize, eq27_model, split_delay

__all__ = ['delayed_stage', 'closed_loop_radius', 'delay_margin_s', 'DelayMargin',
           'frozen_mvstc_controller']

_MVSTC_MEMORY = ('y_history', 'u_history', 'observer_errors', 'observer_predictions')
"""What MVSTC's step remembers that its output depends on once Θ is frozen (the
instruments' history only feeds the estimator)."""


def frozen_mvstc_controller(law: SupervisedController,
                            sample_period_s: float) -> control.StateSpace:
    """MVSTC as it stands in ``law`` (its Θ, ρ, weighting, delay and observer as of now),
    the estimator frozen, as a discrete LTI controller error [rad] → u [V] (u = K (r − θ),
    r = 0). Its step (:func:`pos_controller.mvstc.mvstc_begin`, then
    :func:`~pos_controller.mvstc.mvstc_finish` with the demanded input applied) is linear in
    the histories it keeps and the measurement once Θ does not move and c = 0 (a constant
    shifts the input, not the loop's stability): the matrices are its answers to each unit
    state and unit measurement. Learning is skipped (its step count held at 0), the guard,
    the hand-back and the input limit are not part of the linear loop."""
    state = {name: np.array(value, copy=True) for name, value in law.state._asdict().items()}
    state['theta'][-1] = 0.0                                   # c
    template = law.state._replace(**state)
    sizes = [state[name].size for name in _MVSTC_MEMORY]
    n_states = sum(sizes)
    columns = np.zeros((n_states + 2, n_states + 2))     # [x'; u] per unit [x; y]
    for j in range(n_states + 2):
        unit = np.zeros(n_states + 2)
        unit[j] = 1.0
        at = 0
        for name, size in zip(_MVSTC_MEMORY, sizes, strict=True):
            getattr(template, name).ravel()[:] = unit[at:at + size]
            at += size
        counts = template.counts.copy()
        counts[0]['steps'] = 0                                 # no learning
        small = np.zeros(8)
        demand, minimum_variance, rest, prediction = small[0:2], small[2:4], small[4:6], small[6:8]
        p = live_parameters(template.params.copy(), template.control.copy())
        mvstc_begin(np.zeros(2), unit[n_states:], template, template.settings[0], p, counts[0],
                    demand, minimum_variance, rest)
        u = demand.copy()
        mvstc_finish(u, template, counts[0], rest, prediction)
        columns[:n_states, j] = np.concatenate([getattr(template, name).ravel()
                                                for name in _MVSTC_MEMORY])
        columns[n_states:, j] = u
    a, b = columns[:n_states, :n_states], columns[:n_states, n_states:]
    c, d = columns[n_states:, :n_states], columns[n_states:, n_states:]
    # The law maps the measurement θ to u; the loop's controller takes e = −θ.
    return control.ss(a, -b, c, -d, sample_period_s)


def delayed_stage(model: ContinuousStageModel, sample_period_s: float,
                  delay_s: float) -> control.StateSpace:
    """The stage's exact discrete model [rad/V] with its input ``delay_s`` late (module
    docstring): states x (8), the previous delayed input (2) and n unit delays per input."""
    ts = sample_period_s
    periods, fraction_s = split_delay(delay_s, ts)
    d = discretize(model, ts, fraction_s)
    if delay_s == 0.0:
        return control.ss(d.ad, d.bd, d.c, np.zeros((2, 2)), ts)
    # x(k+1) = Ad x + Bd w(k) + Bd_late p(k), p(k+1) = w(k), w = the input n periods late.
    a = np.block([[d.ad, d.bd_late], [np.zeros((2, 10))]])
    b = np.vstack([d.bd, np.eye(2)])
    c = np.hstack([d.c, np.zeros((2, 2))])
    stage = control.ss(a, b, c, np.zeros((2, 2)), ts)
    if periods == 0:
        return stage
    line = control.ss(np.eye(periods, k=-1), np.eye(periods, 1), np.eye(1, periods, periods - 1),
                      0, ts)
    return stage * control.append(line, line)


def closed_loop_radius(controller: control.StateSpace, sample_period_s: float,
                       delay_s: float, model: Optional[ContinuousStageModel] = None) -> float:
    """Spectral radius of the loop u = K (r − θ) on the stage delayed by ``delay_s`` [s]
    (Eq. 27 in rad/V unless ``model``)."""
    stage = delayed_stage(eq27_model() if model is None else model, sample_period_s, delay_s)
    return float(np.max(np.abs(control.feedback(stage * controller, np.eye(2)).poles())))


@dataclass(frozen=True)
class DelayMargin:
    """``margin_s``: the smallest extra delay at which the loop is not stable [s] (inf if
    none up to the scan's end); ``nominal_radius``: the loop's radius without extra delay;
    ``radius_below`` and ``radius_above``: at 0.9 and 1.1 × the margin."""

    margin_s: float
    nominal_radius: float
    radius_below: float
    radius_above: float


def delay_margin_s(controller: control.StateSpace, sample_period_s: float,
                   max_delay_s: float = 1e-3, resolution_s: float = 1e-6,
                   model: Optional[ContinuousStageModel] = None) -> DelayMargin:
    """The delay margin of the loop (module docstring): scanned from 0 to ``max_delay_s`` in
    steps of ``resolution_s``, the first unstable step bisected to 1e-9 s."""
    def radius(delay):
        return closed_loop_radius(controller, sample_period_s, delay, model)

    nominal = radius(0.0)
    if nominal >= 1.0:
        return DelayMargin(0.0, nominal, nominal, nominal)
    stable, delay = 0.0, resolution_s
    while delay <= max_delay_s and radius(delay) < 1.0:
        stable, delay = delay, delay + resolution_s
    if delay > max_delay_s:
        return DelayMargin(float('inf'), nominal, float('nan'), float('nan'))
    unstable = delay
    while unstable - stable > 1e-9:
        middle = 0.5 * (stable + unstable)
        stable, unstable = (middle, unstable) if radius(middle) < 1.0 else (stable, middle)
    return DelayMargin(unstable, nominal, radius(0.9 * unstable), radius(1.1 * unstable))

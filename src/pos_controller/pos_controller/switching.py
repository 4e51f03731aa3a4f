"""MVSTC's model switching (Shao et al. 2020 have none; :mod:`pos_controller.mvstc`).

Model switching (``model_switching``): a standby candidate model (the loaded stage's fit at
``loaded_frequency_hz``, or the unloaded one when the initial model is the loaded fit) runs
beside the estimate, its constant tracking its own residual. Both predict each newest
measurement; the mean squares of the step-to-step change of each prediction error (a constant
offset cancels in it) are averaged over ``switch_time_constant_steps``; when the standby's is
below ``switch_ratio`` of the active's and the active's is above ``switch_min_error_urad``²,
for ``switch_time_constant_steps`` steps in a row (an outlier does not switch), the standby
becomes the active model, keeping its dynamics (their covariance is zeroed: a candidate is
used as it stands, the constant adapts), with its own ``alternate_observer_pole``; a
``model_switch`` event says so.

The kernels are inlined into MVSTC's step (:func:`pos_controller.mvstc.mvstc_begin`); the
state is MVSTC's (``standby_theta``, ``previous_errors``, the ``switch_*`` counts).
"""

import math
from functools import lru_cache

import numpy as np
from numba import njit

from pos_controller.rls import vecmat
from pos_stage_model.carma import fit_initial_model
from pos_stage_model.model_file import nominal_stage
from pos_stage_model.perturbation import perturbation

__all__ = ['switch_text', 'fitted_model', 'alternate_theta', 'track_standby', 'maybe_switch']


def switch_text(candidate: int, active: float, other: float) -> str:
    """The text of a model switch to ``candidate`` (0: the initial model), with the mean
    squares of the step-to-step change of its prediction error and of the other's [µrad²]."""
    name = 'the initial model' if candidate == 0 else 'the alternate model'
    return (f'MVSTC switched to {name}: its prediction error changes by {math.sqrt(active):.1f} '
            f'urad rms per step, the other\'s by {math.sqrt(other):.1f} urad')


@lru_cache(maxsize=16)
def _fitted(sample_period_s: float, delay: int, loaded_hz, perturbed: float) -> np.ndarray:
    model = fit_initial_model(sample_period_s, delay, loaded_hz)
    model.flags.writeable = False
    return model


def fitted_model(sample_period_s: float, delay: int, loaded_hz=None, model_file: str = '',
                 loaded_model_file: str = '') -> np.ndarray:
    """A copy of :func:`~pos_stage_model.carma.fit_initial_model` (fitted once per setting
    and perturbation: a fit takes a tenth of a second, and every law built needs one or
    two): of Eq. 27, or of the stage in ``model_file``; with ``loaded_hz`` [Hz] of the
    loaded stage in ``loaded_model_file``, or else of the unloaded one scaled to that
    frequency (:func:`pos_stage_model.model_file.nominal_stage` reads the files)."""
    if loaded_hz is not None and loaded_model_file:
        model = nominal_stage(loaded_model_file, 1.0, True, "parameter 'mvstc.loaded_model_file'")
        return fit_initial_model(sample_period_s, delay, None, model=model)
    if model_file:
        model = nominal_stage(model_file, 1.0, False, "parameter 'mvstc.model_file'")
        return fit_initial_model(sample_period_s, delay, loaded_hz, model=model)
    return _fitted(sample_period_s, delay, loaded_hz, perturbation()).copy()


def alternate_theta(config, sample_period_s: float,
                     theta0: np.ndarray) -> np.ndarray:
    """The other candidate of model switching: the loaded fit, or the unloaded fit when the
    initial model is the loaded one (zeros without switching)."""
    if not config.model_switching:
        return np.zeros_like(theta0)
    loaded = None if config.initial_model == 'zoh_fit_loaded' else config.loaded_frequency_hz
    return fitted_model(sample_period_s, config.measurement_delay_steps, loaded,
                        config.model_file, config.loaded_model_file)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def track_standby(phi, target, s, settings, counts, active, standby):
    """Both candidates' prediction errors of the newest measurement, the mean squares of
    their step-to-step changes averaged (a constant offset cancels in the change, so an
    adapting constant cannot make a wrong model look right); the standby's constant follows
    its own residual (``active``, ``standby``: scratch (2,))."""
    theta, other, previous = s.theta, s.standby_theta, s.previous_errors
    n = theta.shape[0]
    rate = settings.switch_rate
    vecmat(phi, theta, active)
    vecmat(phi, other, standby)
    for i in range(2):
        active[i] = target[i] - active[i]
        standby[i] = target[i] - standby[i]
    for i in range(2):
        other[n - 1, i] = other[n - 1, i] + rate * standby[i]
    for index in range(2):
        error = active if index == 0 else standby
        change0 = error[0] - previous[index, 0]
        change1 = error[1] - previous[index, 1]
        previous[index, 0], previous[index, 1] = error[0], error[1]
        square = (change0 * change0 + change1 * change1) * 0.5
        if index == 0:
            mean = counts.switch_error_active
            counts.switch_error_active = mean + rate * (square - mean)
        else:
            mean = counts.switch_error_standby
            counts.switch_error_standby = mean + rate * (square - mean)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def maybe_switch(s, settings, counts):
    """Make the standby model the active one when it predicts clearly better, for
    ``switch_steps`` in a row (a sensor spike must reach the guard, not a switch)."""
    theta, other, covariance = s.theta, s.standby_theta, s.covariance
    n = theta.shape[0]
    active, standby = counts.switch_error_active, counts.switch_error_standby
    counts.switched = False
    better = standby < settings.switch_ratio * active and active > settings.switch_min_error2
    counts.switch_run = counts.switch_run + 1 if better else 0
    if counts.switch_run < settings.switch_steps:
        return
    counts.switch_run = 0
    for i in range(n):
        for m in range(2):
            theta[i, m], other[i, m] = other[i, m], theta[i, m]
    # A candidate is used as it stands: its dynamics get no more updates.
    for i in range(n - 1):
        for j in range(n):
            covariance[i, j] = 0.0
            covariance[j, i] = 0.0
    for r in range(2):
        for c in range(2):
            s.b0_initial[r, c] = theta[4 + c, r]
    counts.switch_error_active, counts.switch_error_standby = standby, active
    previous = s.previous_errors
    for m in range(2):
        previous[0, m], previous[1, m] = previous[1, m], previous[0, m]
    counts.candidate = 1 - counts.candidate
    counts.switched = True
    counts.last_change = 0.0            # a switch is not the estimates bursting

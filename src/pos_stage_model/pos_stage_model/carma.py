"""The CARMA model of the stage that MVSTC starts from (ROS-free): fitted, or as printed.

Per output row, Y(k+1) = G0 Y(k−d) + G1 Y(k−d−1) + B0 U(k) + Σ_{j=1}^{d+1} Bj U(k−j) + c,
Y in µrad and U in V, d the measurement delay in samples (0: Eq. 33 of the paper). The
parameter matrix Θ (n × 2, one column per output) multiplies the regressor
φ(k) = [Y(k−d); Y(k−d−1); U(k); U(k−1); ...; U(k−d−1); 1] whose element names are
:func:`regressor_names`.

- :func:`fit_initial_model`: least squares on the exact ZOH of Eq. 27 (or of the loaded
  stage) excited by white noise. A single second-order A per row cannot match the exact
  plant, whose rows mix two denominators (Gxx 710 Hz, Gxy 701 Hz); the fit's relative
  residual is about 1e-4. Computed in scalar code — the paths' difference equations, a
  Householder QR whose inner products are ``math.fsum`` (correctly rounded) — so the fit is
  the same on every CPU (LAPACK's least squares calls BLAS, whose kernels, chosen by CPU,
  round differently).
- ``EQ30_PRINTED``: the paper's printed Eq. 30 (A with diag(−3.599, −3.598) and
  diag(1.983, 1.984), an unstable A: the sums of each row's two Eq. 28 denominators, see
  the paper digest) with the printed B0, B1 of Eq. 29.
"""

import math
from functools import lru_cache
from typing import Optional, Tuple

import numpy as np

from pos_stage_model.model import (PATHS, ContinuousStageModel, SecondOrderPath, eq27_model,
                                   loaded_model, path_zoh_coefficients)
from pos_stage_model.model_file import model_key
from pos_stage_model.perturbation import perturb_last_bits

__all__ = ['EQ30_PRINTED', 'regressor_names', 'fit_initial_model', 'printed_initial_model']

EQ30_PRINTED = {
    'G0': np.diag([3.599, 3.598]), 'G1': np.diag([-1.983, -1.984]),
    'B0': np.array([[23.49, 0.3355], [0.2766, 22.50]]),
    'B1': np.array([[23.43, 0.3347], [0.2778, 22.45]]),
}
"""The paper's printed initial model (Eq. 30 and the B of Eq. 29), µrad and V."""


def regressor_names(delay: int) -> Tuple[str, ...]:
    """Names of the regressor elements for a measurement delay of ``delay`` samples."""
    names = ['y(k-d).x', 'y(k-d).y', 'y(k-d-1).x', 'y(k-d-1).y', 'u(k).x', 'u(k).y']
    for lag in range(1, delay + 2):
        names += [f'u(k-{lag}).x', f'u(k-{lag}).y']
    return tuple(names + ['1'])


def printed_initial_model() -> np.ndarray:
    """Θ of the paper's printed Eq. 30 with B0, B1 (no delay, constant term 0)."""
    p = EQ30_PRINTED
    return np.vstack([p['G0'].T, p['G1'].T, p['B0'].T, p['B1'].T, np.zeros((1, 2))])


def fit_initial_model(sample_period_s: float, delay: int = 0,
                      loaded_frequency_hz: Optional[float] = None, samples: int = 6000,
                      seed: int = 0, model: Optional[ContinuousStageModel] = None
                      ) -> np.ndarray:
    """Θ (n × 2) of the CARMA model fitted to the exact ZOH of Eq. 27 (µrad, V).

    The plant is excited by white noise in u; Θ solves the least-squares problem
    Y(k+1) ≈ Θᵀ φ(k) over the record (constant term 0). ``model`` (gains in µrad/(V·s²),
    e.g. an identified stage's: :func:`pos_stage_model.model_file.nominal_stage` with
    ``gain_scale=1.0``) is fitted instead of Eq. 27; with ``loaded_frequency_hz`` [Hz] its
    loaded stage (:func:`~pos_stage_model.model.loaded_model`). Cached. Under
    ``POS_PERTURB_LAST_BITS`` (:mod:`pos_stage_model.perturbation`) Θ is perturbed by that
    relative amount.
    """
    paths = None if model is None else model_key(model)
    theta = _fitted_model(float(sample_period_s), int(delay), loaded_frequency_hz,
                          int(samples), int(seed), paths).copy()
    label = f'carma.fit.{delay}.{loaded_frequency_hz}' + ('' if paths is None else
                                                         f'.{hash(paths)}')
    return perturb_last_bits(theta, label)


@lru_cache(maxsize=16)
def _fitted_model(sample_period_s: float, delay: int, loaded_frequency_hz, samples: int,
                  seed: int, paths=None) -> np.ndarray:
    continuous = eq27_model(gain_scale=1.0) if paths is None else ContinuousStageModel(
        {name: SecondOrderPath(*path) for name, path in zip(PATHS, paths, strict=True)})
    if loaded_frequency_hz is not None:
        continuous = loaded_model(continuous, loaded_frequency_hz)
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((samples, 2))
    y = np.zeros((samples, 2))
    for name in PATHS:
        (b1, b2), (_, a1, a2) = path_zoh_coefficients(continuous.paths[name], sample_period_s)
        y[:, 0 if name[0] == 'x' else 1] += _path_response(
            float(b1), float(b2), float(a1), float(a2), u[:, 0 if name[1] == 'x' else 1])
    start = delay + 2 + delay
    k = np.arange(start, samples - 1)
    phi = np.column_stack([y[k - delay], y[k - delay - 1], u[k]]
                          + [u[k - lag] for lag in range(1, delay + 2)])
    theta = np.zeros((phi.shape[1] + 1, 2))
    theta[:-1] = _least_squares(phi, y[k + 1])
    return theta


def _path_response(b1: float, b2: float, a1: float, a2: float, u: np.ndarray) -> np.ndarray:
    """y(k) = b1 u(k−1) + b2 u(k−2) − a1 y(k−1) − a2 y(k−2), from rest, in that order of
    operations (scalar: the same on every CPU)."""
    y = [0.0] * len(u)
    values = u.tolist()
    for k in range(1, len(values)):
        acc = b1 * values[k - 1] - a1 * y[k - 1]
        if k >= 2:
            acc = acc + b2 * values[k - 2] - a2 * y[k - 2]
        y[k] = acc
    return np.array(y)


def _least_squares(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x minimising ‖a x − b‖ (a (N, p) of full column rank, b (N, m)) by Householder QR
    with correctly rounded inner products (``math.fsum``): no BLAS, the same on every CPU."""
    work = np.column_stack([a, b]).astype(float)
    rows, columns = a.shape
    for j in range(columns):
        x = work[j:, j]
        alpha = -math.copysign(math.sqrt(math.fsum(x * x)), x[0])
        v = x.copy()
        v[0] = v[0] - alpha
        length2 = math.fsum(v * v)
        if length2 == 0.0:
            continue
        block = work[j:, j:]
        # Each column's inner product with v correctly rounded, then its reflection.
        scales = np.array([2.0 * math.fsum(products) / length2
                           for products in (v[:, None] * block).T.tolist()])
        work[j:, j:] = block - np.outer(v, scales)
    solution = np.zeros((columns, b.shape[1]))
    for m in range(b.shape[1]):
        for i in range(columns - 1, -1, -1):
            known = math.fsum(work[i, i + 1:columns] * solution[i + 1:, m])
            solution[i, m] = (work[i, columns + m] - known) / work[i, i]
    return solution

"""The CARMA model of the stage that MVSTC starts from (ROS-free): fitted, or as printed.

Per output row, Y(k+1) = G0 Y(k−d) + G1 Y(k−d−1) + B0 U(k) + Σ_{j=1}^{d+1} Bj U(k−j) + c,
Y in µrad and U in V, d the measurement delay in samples (0: Eq. 33 of the paper). The
parameter matrix Θ (n × 2, one column per output) multiplies the regressor
φ(k) = [Y(k−d); Y(k−d−1); U(k); U(k−1); ...; U(k−d−1); 1] whose element names are
:func:`regressor_names`.

- :func:`fit_initial_model`: least squares on the exact ZOH of Eq. 27 (or of the loaded
  stage) excited by white noise. A single second-order A per row cannot match the exact
  plant, whose rows mix two denominators (Gxx 710 Hz, Gxy 701 Hz); the fit's relative
  residual is about 1e-4.
- ``EQ30_PRINTED``: the paper's printed Eq. 30 (A with diag(−3.599, −3.598) and
  diag(1.983, 1.984), an unstable A: the sums of each row's two Eq. 28 denominators, see
  the paper digest) with the printed B0, B1 of Eq. 29.
"""

from functools import lru_cache
from typing import Optional, Tuple

import numpy as np

from pos_stage_model.model import discretize, eq27_model, loaded_model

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
                      seed: int = 0) -> np.ndarray:
    """Θ (n × 2) of the CARMA model fitted to the exact ZOH of Eq. 27 (µrad, V).

    The plant is excited by white noise in u; Θ solves the least-squares problem
    Y(k+1) ≈ Θᵀ φ(k) over the record (constant term 0). With ``loaded_frequency_hz`` [Hz]
    the loaded stage is fitted instead. Cached: the fit takes about 50 ms.
    """
    return _fitted_model(float(sample_period_s), int(delay), loaded_frequency_hz, int(samples),
                         int(seed)).copy()


@lru_cache(maxsize=16)
def _fitted_model(sample_period_s: float, delay: int, loaded_frequency_hz, samples: int,
                  seed: int) -> np.ndarray:
    continuous = eq27_model(gain_scale=1.0)
    if loaded_frequency_hz is not None:
        continuous = loaded_model(continuous, loaded_frequency_hz)
    model = discretize(continuous, sample_period_s)
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((samples, 2))
    x = np.zeros(8)
    y = np.empty((samples, 2))
    for k in range(samples):
        y[k] = model.c @ x
        x = model.ad @ x + model.bd @ u[k]
    start = delay + 2 + delay
    rows, targets = [], []
    for k in range(start, samples - 1):
        rows.append(np.concatenate([y[k - delay], y[k - delay - 1], u[k],
                                    *[u[k - lag] for lag in range(1, delay + 2)], [0.0]]))
        targets.append(y[k + 1])
    phi = np.array(rows)
    theta = np.zeros((phi.shape[1], 2))
    theta[:-1], *_ = np.linalg.lstsq(phi[:, :-1], np.array(targets), rcond=None)
    return theta

"""Recursive least squares for several outputs sharing one regressor (ROS-free).

Model: y(k) = Θᵀ φ(k) + e(k), Θ ∈ R^{n×m} (one column per output), φ ∈ Rⁿ, with the
parameters drifting as random walks of covariance Q per step and e of variance r (the
Kalman-filter view of RLS). Each sample::

    ε   = y − Θᵀ φ                          prediction error (m,)
    K   = P φ / (λ r + φᵀ P φ)
    Θ  ← Θ + K εᵀ
    P  ← (P − K φᵀ P) / λ + Q

with forgetting factor λ ∈ (0, 1] (1 = none). Forgetting alone inflates P in every direction
the data do not excite — a 1 Hz circle excites few — until an estimate bursts; Q instead
lets each parameter drift at its own rate (fast for an offset, slow for the dynamics), and P
stays bounded. Safeguards:

- covariance bounding: least squares keeps P symmetric (against rounding), and each P_ii
  is held at or below ``max_diagonal`` (rows and columns scaled, which keeps P positive
  definite). With instruments P = (P0⁻¹ + Σ z φᵀ / r)⁻¹ is not symmetric, and is not made
  so: without drift, forgetting and bounds the recursion is then exactly the batch
  instrumental-variable estimate (tested, as least squares against its batch form);
- dead zone: no update while every |ε| is within ``dead_zone`` (noise alone does not drift
  the estimates);
- isolated outliers: once ``outlier_warmup_updates`` updates are done, a sample with
  max |ε| above ``outlier_threshold`` is not learned (a sensor glitch, a stray value) if no
  other outlier came in the ``outlier_window`` samples before it. After a real change (a
  load mounted) the samples disagree with the old model again and again — not necessarily
  each one: an oscillating error crosses zero — so only the first of them is lost;
- the caller may project Θ after the update (see :mod:`pos_controller.mvstc`).

Products and sums run in the order :mod:`pos_common.ordered` states, which the compiled
kernel (:mod:`pos_controller.kernels`) repeats, so that both give the same numbers.
"""

from dataclasses import dataclass

import numpy as np

from pos_common.ordered import dot, matvec, vecmat

__all__ = ['RlsConfig', 'RecursiveLeastSquares']


@dataclass(frozen=True)
class RlsConfig:
    """RLS settings (units follow the regressor's and the outputs').

    Attributes
    ----------
    forgetting : float in (0, 1]
    noise_variance : float > 0
        Variance r of the equation error (output units squared).
    dead_zone : float >= 0
        No update while max |ε| <= dead_zone (output units).
    outlier_threshold : float >= 0
        A sample with max |ε| above it is an outlier (output units; 0: none is).
    outlier_window : int >= 1
        An outlier is isolated (not learned) when none came in this many samples before
        it [samples].
    outlier_warmup_updates : int >= 0
        Updates before the outlier test begins (the initial model converging) [-].
    """

    forgetting: float = 1.0
    noise_variance: float = 1.0
    dead_zone: float = 0.0
    outlier_threshold: float = 0.0
    outlier_window: int = 1
    outlier_warmup_updates: int = 0


class RecursiveLeastSquares:
    """Multi-output RLS with a shared covariance (see module docstring)."""

    def __init__(self, theta0: np.ndarray, covariance0: np.ndarray, config: RlsConfig,
                 drift: np.ndarray = None, max_diagonal: np.ndarray = None):
        n = len(theta0)
        self.config = config
        self.theta = np.array(theta0, dtype=float)
        self.covariance = np.array(covariance0, dtype=float)
        self.drift = np.zeros(n) if drift is None else np.asarray(drift, dtype=float)
        self.max_diagonal = (np.diag(self.covariance).copy() if max_diagonal is None
                             else np.asarray(max_diagonal, dtype=float))
        self.updates = 0
        self.since_outlier = 0        # samples since the last outlier
        self.outliers_ignored = 0     # isolated outliers not learned

    def update(self, phi: np.ndarray, y: np.ndarray, instrument: np.ndarray = None
               ) -> np.ndarray:
        """One sample; return the prediction error ε (m,) made before the update.

        With ``instrument`` z (n,), the instrumental-variable form: K = P z / (λ r + φᵀ P z),
        P ← (P − K φᵀ P) / λ + Q — consistent when φ holds noisy measurements and z does not.
        """
        error = np.asarray(y, dtype=float) - vecmat(phi, self.theta)
        largest = np.max(np.abs(error))
        if self._isolated_outlier(largest) or largest <= self.config.dead_zone:
            return error
        lam = self.config.forgetting
        z = phi if instrument is None else instrument
        p_z = matvec(self.covariance, z)
        gain = p_z / (lam * self.config.noise_variance + dot(phi, p_z))
        theta = self.theta + np.outer(gain, error)
        covariance = (self.covariance - np.outer(gain, vecmat(phi, self.covariance))) / lam
        covariance[np.diag_indices_from(covariance)] += self.drift
        if instrument is None:
            covariance = 0.5 * (covariance + covariance.T)
        diagonal = np.diag(covariance)
        if np.any(diagonal > self.max_diagonal):
            scale = np.sqrt(np.minimum(1.0, self.max_diagonal / np.maximum(diagonal, 1e-300)))
            covariance *= np.outer(scale, scale)
        if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(covariance))):
            return error      # nothing non-finite enters θ or P: the update is skipped
        self.theta[:] = theta
        self.covariance = covariance
        self.updates += 1
        return error

    def _isolated_outlier(self, largest: float) -> bool:
        """Whether a sample of max |ε| = ``largest`` is an isolated outlier (not learned)."""
        config = self.config
        if config.outlier_threshold <= 0:
            return False
        if largest <= config.outlier_threshold:
            self.since_outlier += 1
            return False
        isolated = (self.since_outlier >= config.outlier_window
                    and self.updates >= config.outlier_warmup_updates)
        self.since_outlier = 0
        self.outliers_ignored += isolated
        return isolated

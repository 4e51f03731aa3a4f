"""MVSTC: the multivariable self-tuning controller of Shao et al. (2020), Eqs. 29–37.

Notation of the paper (Y = [θx, θy]ᵀ in µrad — the controller works in µrad internally, as
the paper's coefficients do — and U = [ux, uy]ᵀ in V). CARMA model, C = I::

    A(z⁻¹) Y(k) = z⁻¹ B(z⁻¹) U(k) + e(k),   A = I − z⁻¹ (G0 + G1 z⁻¹),   B = B0 + B1 z⁻¹
    ⇒  Y(k+1) = G0 Y(k) + G1 Y(k−1) + B0 U(k) + B1 U(k−1) + e(k+1)            (Eq. 33)

with full 2×2 G0, G1, B0, B1 (cross-coupling is in the model) and, here, a constant term
c (the mean of e: it absorbs slowly varying offsets such as the hysteresis of the stacks).
One-step-ahead cost (Eq. 31), with Yr(k) = r((k+1)Ts) the reference for Y(k+1)::

    J = ‖Ŷ(k+1) − Yr(k)‖² + W(U(k))

Write Ŷ(k+1) = B0 U(k) + F(k), F(k) = G0 Y(k) + G1 Y(k−1) + B1 U(k−1) + c. Setting
∂J/∂U(k) = 0 (Eq. 35) gives, for the two weightings (``weighting`` in YAML):

- ``paper`` — W = ‖Λ U(k)‖², Λ = μ I (the paper, faithful; Eq. 36 written out)::

      H U(k) = Yr(k) − G0 Y(k) − G1 Y(k−1) − B1 U(k−1) − c,    H = B0 + B0⁻ᵀ ΛᵀΛ

  It leaves a static offset: for a scalar loop λA(1) / (B(1) + λA(1)), λ = μ² / b0 (about
  1 % at μ = 7.5), and μ does not scale with the plant (B0 is 65× smaller with the antenna).
- ``relative_steady_state`` (default) — W = ρ ‖B0 (U(k) − U_ss(k))‖², with U_ss the input
  that holds Y = Yr at rest in the current model, (I − G0 − G1) Yr = B(1) U_ss + c::

      U(k) = [ B0⁻¹ (Yr(k) − F(k)) + ρ U_ss(k) ] / (1 + ρ)

  The weight is measured in output units through the current B0, so it scales with the
  plant gain (ρ plays the part of μ² / b0², ρ = 0.1 ↔ the paper's μ = 7.5 on the unloaded
  stage), and it vanishes when U = U_ss, so there is no static offset. The closed loop's
  characteristic polynomial is that of the paper's weighting, B(z⁻¹)/b0 + ρ A(z⁻¹): the
  zeros at z ≈ −0.9976 are not cancelled, and ρ also divides the noise gain by 1 + ρ.
  The best ρ depends on the plant (the noise gain grows as 1/B0, the damping falls with ρ),
  so ρ follows the estimate: ρ_eff = ρ (‖B0‖ / ‖B0 initial‖)^γ, γ = ``rho_gain_exponent``
  (0.4 shipped: ρ = 10 on the unloaded stage, about 2 on the loaded one, where ρ = 10 leaves
  the closed-loop poles at 706 Hz with ζ = 0.11 and the noise rings there).
  (Weighting the increment U(k) − U(k−1) instead is offset-free too, but slows the input
  against a 710 Hz mode with ζ = 0.008: the loop is unstable for ρ above about 0.3.)

Self-tuning, two forms (``form``):

- ``explicit`` (default): RLS estimates [G0 G1 B0 B1 c] per output row from the regressor
  φ(k) = [Y(k); Y(k−1); U(k); U(k−1); 1], and the law is built from the current B0 each
  step. B0 is projected after each update so it stays invertible and well conditioned
  (diagonal ≥ ``b0_min_fraction`` of its initial value, off-diagonal ≤ ``max_coupling`` of
  the diagonal).
- ``implicit`` (the paper's Eq. 37, only with ``weighting: paper``): with the fixed initial
  B0 in the weighting term, Y(k+1) + B0⁻ᵀΛᵀΛ U(k) = G0 Y(k) + G1 Y(k−1) + H U(k) + B1 U(k−1)
  + c is measurable at k+1, so RLS estimates the controller's own parameters [G0 G1 H B1 c]
  and U(k) = H⁻¹(Yr − G0 Y − G1 Y(k−1) − B1 U(k−1) − c).

Estimator (``estimator``): ``least_squares`` is plain RLS on φ. Its regressor holds noisy
measurements, and at 10 kHz the step-to-step change of Y is far below the sensor noise, so
least squares is biased (errors in variables) — harmless while the initial model is kept,
fatal when the plant changes (the antenna). ``instrumental_variable`` (default) uses as
instruments the same regressor with the measurements replaced by the outputs of an auxiliary
model driven by U (the current estimate run on its own outputs, pulled back to the
measurement when it strays by more than ``instrument_reset_urad``): noise-free, so the
estimates are consistent.

Measurement delay (``measurement_delay_steps`` d): the measurement at step k is Y(k − d);
the model becomes the (d+1)-step-ahead predictor Y(k+1) = G0 Y(k−d) + G1 Y(k−d−1) +
B0 U(k) + Σ_{j=1}^{d+1} Bj U(k−j) + c (exact for a second-order plant), and the same laws
apply with F(k) holding every term but B0 U(k).

Observer polynomial (``observer_pole`` t): the predictor with C = T = (1 − t z⁻¹)² instead
of the paper's C = I — with T = 1 + t1 z⁻¹ + t2 z⁻², T Ŷ(k+1) = (T − A) Y(k+1) + B U(k) gives
Ŷ(k+1) = F(k) + B0 U(k) + t1 ε(k) + t2 ε(k−1), ε the observer's own prediction errors of the
measurements; the laws above then aim this Ŷ. It lowers the noise gain to the input (the
closed loop keeps its reference response; measurement noise reaches the tilt as
(1 − A/T) n instead of (1 − A) n) at the price of a slower rejection of model error (1/T(1)).
With a delay (d > 0) the same correction is applied to the (d+1)-step predictor.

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

Initial model (``initial_model``): ``zoh_fit`` (default) — [G0 G1 B0 B1] fitted by least
squares to the exact ZOH of Eq. 27 excited by white noise (a single second-order A per row
cannot match the exact plant, whose rows mix two denominators; the fit's relative residual
is about 1e-4); ``eq30_printed`` — the paper's printed Eq. 30 (A with diag(−3.599, −3.598)
and diag(1.983, 1.984), an unstable A: see the paper digest) with its printed B0, B1.
"""

import math
from dataclasses import dataclass, replace
from typing import List, NamedTuple, Optional, Tuple

import numpy as np

from pos_common.message_constants import HEALTH_OK, SOURCE_MVSTC
from pos_common.ordered import inv2, matvec, norm, solve2, total, vecmat
from pos_common.param_spec import parameter_fields
from pos_controller.errors import ControllerConfigError
from pos_controller.law import Estimates, LawOutput, write_estimates
from pos_controller.parameters import ESTIMATORS, FORMS, INITIAL_MODELS, PARAMETERS, WEIGHTINGS
from pos_controller.rls import RecursiveLeastSquares, RlsConfig
from pos_stage_model.carma import fit_initial_model, printed_initial_model, regressor_names
from pos_stage_model.units import URAD

__all__ = ['MvstcConfig', 'Mvstc', 'MvstcProposal', 'switch_text', 'outlier_threshold',
           'WEIGHTINGS', 'FORMS', 'INITIAL_MODELS', 'ESTIMATORS']

URAD_PER_RAD = 1e6


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, prefix='mvstc.', error=ControllerConfigError,
                  names={'u_limit_v': 'u_limit_v'})
class MvstcConfig:
    """MVSTC settings (see the module docstring for each).

    Defaults and ranges come from the parameters ``mvstc.*`` and ``u_limit_v``
    (:mod:`pos_controller.parameters`).

    Attributes
    ----------
    form, weighting, initial_model : str
    mu : float >= 0
        Λ = μ I of the ``paper`` weighting [µrad/V].
    rho : float >= 0
        Relative weight of ``relative_steady_state`` at the initial B0 [-].
    rho_gain_exponent : float
        γ of ρ_eff = ρ (‖B0‖ / ‖B0 initial‖)^γ (0: ρ fixed) [-].
    forgetting : float in (0, 1]
    initial_covariance_y, initial_covariance_u, initial_covariance_c : float > 0
        Initial variance of the Y, U and constant coefficients [1, µrad²/V², µrad²]; also
        the bound on each one's variance.
    drift_y, drift_u, drift_c : float >= 0
        Random-walk variance per step of the same coefficients (how fast each may change).
    noise_variance_urad2 : float > 0
        Variance of the equation error [µrad²] (the sensor noise, about 0.5).
    dead_zone_urad : float >= 0
    outlier_threshold_sigma : float >= 0
        Outlier test of the RLS at this many √noise_variance (0: off) [-].
    outlier_window, outlier_warmup_updates : int
        Samples without an outlier that make the next one isolated; updates before the
        test begins [-].
    b0_min_fraction, max_coupling : float
        B0 projection: diagonal ≥ fraction × initial, |off-diagonal| ≤ coupling × diagonal.
    measurement_delay_steps : int >= 0
    estimator : str
        One of ``ESTIMATORS``.
    instrument_reset_urad : float > 0
        Largest gap between the auxiliary model and the measurement [µrad].
    u_limit_v : float > 0
    """

    form: str
    weighting: str
    initial_model: str
    mu: float
    rho: float
    forgetting: float
    initial_covariance_y: float
    initial_covariance_u: float
    initial_covariance_c: float
    drift_y: float
    drift_u: float
    drift_c: float
    noise_variance_urad2: float
    dead_zone_urad: float
    outlier_threshold_sigma: float
    outlier_window: int
    outlier_warmup_updates: int
    b0_min_fraction: float
    max_coupling: float
    measurement_delay_steps: int
    estimator: str
    instrument_reset_urad: float
    rho_gain_exponent: float
    observer_pole: float
    model_switching: bool
    alternate_observer_pole: float
    switch_ratio: float
    switch_min_error_urad: float
    switch_time_constant_steps: int
    loaded_frequency_hz: float
    u_limit_v: float

    def __post_init__(self):
        if self.form == 'implicit' and self.weighting != 'paper':
            raise ControllerConfigError(
                "parameter 'mvstc.form' = 'implicit': needs 'mvstc.weighting' = 'paper' "
                f"(it is {self.weighting!r})")
        if self.model_switching and self.form == 'implicit':
            raise ControllerConfigError(
                "parameter 'mvstc.model_switching' = True: needs 'mvstc.form' = 'explicit' "
                "(the implicit form identifies the controller, not a model to switch)")
        if self.initial_model == 'eq30_printed' and self.measurement_delay_steps:
            raise ControllerConfigError(
                "parameter 'mvstc.initial_model' = 'eq30_printed': has no delayed form "
                "(needs 'mvstc.measurement_delay_steps' = 0)")


def outlier_threshold(config: MvstcConfig) -> float:
    """The RLS outlier threshold of ``config`` [µrad] (0: no outlier test)."""
    return config.outlier_threshold_sigma * math.sqrt(config.noise_variance_urad2)


def switch_text(candidate: int, active: float, other: float) -> str:
    """The text of a model switch to ``candidate`` (0: the initial model), with the mean
    squares of the step-to-step change of its prediction error and of the other's [µrad²]."""
    name = 'the initial model' if candidate == 0 else 'the alternate model'
    return (f'MVSTC switched to {name}: its prediction error changes by {math.sqrt(active):.1f} '
            f'urad rms per step, the other\'s by {math.sqrt(other):.1f} urad')


class MvstcProposal(NamedTuple):
    """What MVSTC demands for step k, before the input is decided (see :meth:`Mvstc.begin`).

    demand_v : (2,) input the law asks for, unsaturated [V]
    minimum_variance_v : (2,) the minimum-variance input B0⁻¹ (Yr − F) [V]
    rest_urad : (2,) F(k), the prediction of Y(k+1) without B0 U(k) [µrad]
    """

    demand_v: np.ndarray
    minimum_variance_v: np.ndarray
    rest_urad: np.ndarray


class Mvstc:
    """The controller: ``update(reference, measured) → (u, saturated, terms)`` (SI in/out).

    ``reference`` is r(k+1) [rad] and ``measured`` the measurement of step k [rad].
    """

    source = SOURCE_MVSTC
    health = HEALTH_OK
    term_layout = 'prediction_x_urad,prediction_y_urad,mv_x_v,mv_y_v'

    def __init__(self, config: MvstcConfig, sample_period_s: float):
        self.config = config
        self.sample_period_s = sample_period_s
        self.delay = config.measurement_delay_steps
        self.names = regressor_names(self.delay)
        theta0 = self._initial_theta(config, sample_period_s)
        self.b0_initial = theta0[4:6].T.copy()
        inputs = 2 * (self.delay + 2)
        rows = np.array([config.initial_covariance_y] * 4 + [config.initial_covariance_u] * inputs
                        + [config.initial_covariance_c])
        drift = np.array([config.drift_y] * 4 + [config.drift_u] * inputs + [config.drift_c])
        self.fixed_weight = None
        if config.form == 'implicit':
            # Implicit: the B0 slot holds H = B0 + B0⁻ᵀΛᵀΛ, with B0 fixed at its initial value.
            self.fixed_weight = inv2(self.b0_initial).T * config.mu**2
            theta0[4:6] = (self.b0_initial + self.fixed_weight).T
        self.rls = RecursiveLeastSquares(
            theta0, np.diag(rows),
            RlsConfig(config.forgetting, config.noise_variance_urad2, config.dead_zone_urad,
                      outlier_threshold(config), config.outlier_window,
                      config.outlier_warmup_updates),
            drift=drift, max_diagonal=rows)
        history = self.delay + 3
        self.y_history = np.zeros((history, 2))     # measurements, newest first [µrad]
        self.yhat_history = np.zeros((history, 2))  # auxiliary-model outputs (instruments)
        self.u_history = np.zeros((2 * self.delay + 4, 2))   # applied inputs, newest first
        self.prediction_error = np.zeros(2)
        # The observer's own prediction errors Y − Ŷ_T, newest first [µrad], and its
        # prediction of the newest measurement (made d + 1 steps before).
        self.observer_errors = np.zeros((2, 2))
        self.observer_predictions = np.zeros((self.delay + 1, 2))
        self.last_parameter_change = 0.0
        self.steps = 0
        # Model switching: the standby candidate (its dynamics fixed, its constant tracking
        # its own residual), which candidate is active (0: the initial model), and the
        # mean squares of the step-to-step changes of the prediction errors of [active,
        # standby] [µrad²].
        self.candidate = 0
        self.standby_theta = self._alternate_theta(config, sample_period_s, theta0)
        self.switch_errors = np.zeros(2)
        self.previous_errors = np.zeros((2, 2))      # [active, standby] at the last step
        self.switch_run = 0        # steps in a row the standby has been the clearly better
        self.events: List[Tuple[str, str]] = []

    @staticmethod
    def _initial_theta(config: MvstcConfig, sample_period_s: float) -> np.ndarray:
        if config.initial_model == 'eq30_printed':
            return printed_initial_model()
        loaded = (config.loaded_frequency_hz if config.initial_model == 'zoh_fit_loaded'
                  else None)
        return fit_initial_model(sample_period_s, config.measurement_delay_steps, loaded)

    @staticmethod
    def _alternate_theta(config: MvstcConfig, sample_period_s: float,
                         theta0: np.ndarray) -> np.ndarray:
        """The other candidate of model switching: the loaded fit, or the unloaded fit when
        the initial model is the loaded one (zeros without switching)."""
        if not config.model_switching:
            return np.zeros_like(theta0)
        loaded = (None if config.initial_model == 'zoh_fit_loaded'
                  else config.loaded_frequency_hz)
        return fit_initial_model(sample_period_s, config.measurement_delay_steps, loaded)

    @property
    def observer_pole(self) -> float:
        """The observer pole t of the active candidate model [-]."""
        return (self.config.observer_pole if self.candidate == 0
                else self.config.alternate_observer_pole)

    # -- model access ------------------------------------------------------------------------
    @property
    def theta(self) -> np.ndarray:
        return self.rls.theta

    @property
    def parameter_layout(self) -> str:
        """Names of ``theta.T.ravel()``: output row, then regressor element."""
        return ','.join(f'{row}:{name}' for row in 'xy' for name in self.names)

    def retune(self, **changes) -> None:
        """Change ρ, μ, ρ's gain exponent or the forgetting factor while running."""
        self.config = replace(self.config, **changes)
        if 'forgetting' in changes:
            self.rls.config = replace(self.rls.config, forgetting=changes['forgetting'])
        if 'mu' in changes and self.fixed_weight is not None:
            self.fixed_weight = inv2(self.b0_initial).T * self.config.mu**2

    @property
    def b0(self) -> np.ndarray:
        """Current B0 (2×2, µrad/V); in the implicit form, the fixed initial B0."""
        if self.fixed_weight is not None:
            return self.b0_initial
        return self.rls.theta[4:6].T

    def _regressor(self, y_newest_first, u_now, u_past_newest_first) -> np.ndarray:
        d = self.delay
        return np.concatenate([y_newest_first[0], y_newest_first[1], u_now,
                               *u_past_newest_first[:d + 1], [1.0]])

    def _project(self) -> None:
        """Keep B0 invertible and well conditioned (explicit form)."""
        if self.fixed_weight is not None:
            return
        b0 = self.rls.theta[4:6].T.copy()
        floor = self.config.b0_min_fraction * np.abs(np.diag(self.b0_initial))
        for i in range(2):
            b0[i, i] = max(b0[i, i], floor[i])
        for i, j in ((0, 1), (1, 0)):
            limit = self.config.max_coupling * b0[i, i]
            b0[i, j] = float(np.clip(b0[i, j], -limit, limit))
        self.rls.theta[4:6] = b0.T

    # -- one step ----------------------------------------------------------------------------
    def _learn(self, measured_urad: np.ndarray) -> Optional[np.ndarray]:
        """Update the estimates with the newest measurement Y(k − d); return the auxiliary
        model's output for it (instrumental variables; None without)."""
        d = self.delay
        if self.steps < 2 * d + 3:
            return None
        # The regressor that predicted Y(k−d): measurements Y(k−2d−1), Y(k−2d−2) are
        # y_history[d], y_history[d+1] (newest first, before this step's insert);
        # inputs U(k−d−1) .. U(k−2d−2) are u_history[d] .. u_history[2d+1].
        phi = self._regressor(self.y_history[d:d + 2], self.u_history[d],
                              self.u_history[d + 1:2 * d + 2])
        target = measured_urad.copy()
        if self.fixed_weight is not None:
            target = target + matvec(self.fixed_weight, self.u_history[d])
        before = self.rls.theta.copy()
        instrument = auxiliary = None
        if self.config.estimator == 'instrumental_variable':
            instrument = self._regressor(self.yhat_history[d:d + 2], self.u_history[d],
                                         self.u_history[d + 1:2 * d + 2])
            auxiliary = vecmat(instrument, self.rls.theta)
        if self.config.model_switching:
            self._track_standby(phi, target)
        self.prediction_error = self.rls.update(phi, target, instrument)
        self._project()
        # Relative change of the dynamics (G, B); the constant term may move fast by design.
        scale = max(norm(before[:-1]), 1e-12)
        self.last_parameter_change = norm(self.rls.theta[:-1] - before[:-1]) / scale
        if self.config.model_switching:
            self._maybe_switch()
        return auxiliary

    def _track_standby(self, phi: np.ndarray, target: np.ndarray) -> None:
        """Both candidates' prediction errors of the newest measurement; the mean square
        of their step-to-step changes, averaged, decides (a constant offset cancels in the
        change, so an adapting constant cannot make a wrong model look right); the
        standby's constant follows its own residual, ready for a switch."""
        rate = 1.0 / self.config.switch_time_constant_steps
        active = target - vecmat(phi, self.rls.theta)
        standby = target - vecmat(phi, self.standby_theta)
        self.standby_theta[-1] = self.standby_theta[-1] + rate * standby
        for index, error in enumerate((active, standby)):
            change = error - self.previous_errors[index]
            self.previous_errors[index] = error
            square = (change[0] * change[0] + change[1] * change[1]) * 0.5
            self.switch_errors[index] = (self.switch_errors[index]
                                         + rate * (square - self.switch_errors[index]))

    def _maybe_switch(self) -> None:
        """Make the standby model the active one when it predicts clearly better."""
        c = self.config
        active, standby = self.switch_errors
        better = (standby < c.switch_ratio * active
                  and active > c.switch_min_error_urad * c.switch_min_error_urad)
        # Sustained, not one outlier: a sensor spike must reach the guard, not a switch.
        self.switch_run = self.switch_run + 1 if better else 0
        if self.switch_run < c.switch_time_constant_steps:
            return
        self.switch_run = 0
        theta = self.rls.theta
        switched_to, self.standby_theta = self.standby_theta, theta.copy()
        theta[:] = switched_to
        # A candidate is used as it stands: its dynamics get no more updates.
        covariance = self.rls.covariance
        covariance[:-1, :] = 0.0
        covariance[:, :-1] = 0.0
        self.b0_initial = theta[4:6].T.copy()
        self.switch_errors = np.array([standby, active])
        self.previous_errors = self.previous_errors[::-1].copy()
        self.candidate = 1 - self.candidate
        self.last_parameter_change = 0.0     # a switch is not the estimates bursting
        self.events.append(('model_switch', switch_text(self.candidate, standby, active)))

    def observe(self, measured_rad) -> None:
        """Take the measurement of step k [rad]: learn from it, then remember it."""
        measured = np.asarray(measured_rad, dtype=float) * URAD_PER_RAD
        yhat = self._learn(measured)
        self.y_history = np.roll(self.y_history, 1, axis=0)
        self.y_history[0] = measured
        self.observer_errors = np.roll(self.observer_errors, 1, axis=0)
        self.observer_errors[0] = measured - self.observer_predictions[-1]
        # The auxiliary model runs on its own outputs; it is pulled back to the measurement
        # when it strays (an unstable or badly wrong model must not feed the instruments).
        if yhat is None or np.max(np.abs(yhat - measured)) > self.config.instrument_reset_urad:
            yhat = measured
        self.yhat_history = np.roll(self.yhat_history, 1, axis=0)
        self.yhat_history[0] = yhat

    def propose(self, reference_rad) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(demanded U(k) [V], minimum-variance U [V], prediction without B0 U(k) [µrad])."""
        reference = np.asarray(reference_rad, dtype=float) * URAD_PER_RAD
        theta = self.rls.theta
        # F(k): every term of Ŷ(k+1) but B0 U(k) (the "H" slot in the implicit form).
        rest = vecmat(self._regressor(self.y_history[:2], np.zeros(2),
                                      self.u_history[:self.delay + 1]), theta)
        t = self.observer_pole
        if t:
            rest = rest + (-2.0 * t) * self.observer_errors[0] + (t * t) * self.observer_errors[1]
        if self.config.weighting == 'paper':
            h = theta[4:6].T if self.fixed_weight is not None else (
                self.b0 + inv2(self.b0).T * self.config.mu**2)
            mv = solve2(h, reference - rest)
            return mv, mv, rest
        rho = self.effective_rho
        mv = solve2(self.b0, reference - rest)
        return (mv + rho * self.steady_state_input(reference)) / (1.0 + rho), mv, rest

    @property
    def effective_rho(self) -> float:
        """ρ scaled by (‖B0‖ / ‖B0 initial‖)^γ, γ = ``rho_gain_exponent``."""
        gamma = self.config.rho_gain_exponent
        if not gamma:
            return self.config.rho
        ratio = norm(self.b0) / norm(self.b0_initial)
        return self.config.rho * ratio ** gamma

    def steady_state_input(self, reference_urad: np.ndarray) -> np.ndarray:
        """U_ss holding Y = Yr at rest in the current model [V] (explicit form).

        (I − G0 − G1) Yr = (B0 + Σ Bj) U_ss + c.
        """
        theta = self.rls.theta
        a_at_1 = np.eye(2) - theta[0:2].T - theta[2:4].T
        b_at_1 = np.zeros((2, 2))
        for j in range(self.delay + 2):
            b_at_1 = b_at_1 + theta[4 + 2 * j:6 + 2 * j].T
        return solve2(b_at_1, matvec(a_at_1, reference_urad) - theta[-1])

    def commit(self, u_v) -> None:
        """Record the input actually applied at step k (ours, or the fallback's) [V]."""
        self.u_history = np.roll(self.u_history, 1, axis=0)
        self.u_history[0] = u_v
        self.steps += 1

    def begin(self, reference_rad, measured_rad) -> MvstcProposal:
        """Step k, first half: learn from the measurement of step k [rad] and propose U(k)
        for the reference r(k+1) [rad]."""
        self.observe(measured_rad)
        return MvstcProposal(*self.propose(reference_rad))

    def finish(self, u_v, proposal: MvstcProposal) -> np.ndarray:
        """Step k, second half: the input U(k) applied (ours or another law's) [V]; return
        the prediction of Y(k+1) with it [µrad]."""
        self.commit(u_v)
        prediction = proposal.rest_urad + matvec(self.rls.theta[4:6].T,
                                                 np.asarray(u_v, dtype=float))
        self.observer_predictions = np.roll(self.observer_predictions, 1, axis=0)
        self.observer_predictions[0] = prediction
        return prediction

    def update(self, reference_rad, measured_rad) -> LawOutput:
        """The law on its own: (u (2,) [V], saturated (2,), terms (4,) in ``term_layout``)."""
        proposal = self.begin(reference_rad, measured_rad)
        limit = self.config.u_limit_v
        u = np.clip(proposal.demand_v, -limit, limit)
        prediction = self.finish(u, proposal)
        return LawOutput(u, list(np.abs(proposal.demand_v) > limit),
                         np.concatenate([prediction, proposal.minimum_variance_v]))

    def take_events(self) -> List[Tuple[str, str]]:
        events, self.events = self.events, []
        return events

    def estimates(self) -> Estimates:
        """The parameter estimates, their covariance and the prediction error."""
        covariance = self.rls.covariance
        return Estimates(self.theta.T.ravel(), self.parameter_layout, np.diag(covariance),
                         total(np.diag(covariance)), self.prediction_error * URAD,
                         self.rls.outliers_ignored)

    def estimates_into(self, out: np.ndarray) -> None:
        write_estimates(self.estimates(), out)

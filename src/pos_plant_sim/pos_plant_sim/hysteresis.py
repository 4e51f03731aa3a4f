"""Rate-independent hysteresis of the PZT stacks: Bouc-Wen and Prandtl-Ishlinskii.

Every model maps the *centred* stack voltage v = V − V_bias [V] of each of the four stacks
to an effective centred voltage h(v) [V] (what the stack's elongation corresponds to), so that
without hysteresis h(v) = v and the drive chain is exactly Eq. 27. Inputs are normalised by
the full stroke A = G_amp · u_limit (50 V: u from −5 to +5 V gives v from −50 to +50 V),
ν = v / A.

Bouc-Wen (first order, n = 1; Low & Guo's form for piezo actuators)::

    h(v) = g A (ν − w)        dw = α dν − β |dν| w − γ dν |w|

Rate-independent because w moves only with dν. Each step integrates it exactly
(:func:`bouc_wen_state`: the ODE is linear in w while sgn w and sgn dν hold, and within a
step sgn w changes at most once, at a point found in closed form). A known artefact: small fast
reversals (sensor-noise chatter in u) drain w — a symmetric chatter cycle of amplitude δ
changes w by −2βδw — so the hysteresis state is wiped out and the stage looks linear. The
``reversal_deadband_v`` option (half-width ε) feeds w's evolution through a play operator,
ν_w = P_ε[ν], so reversals smaller than the dead band leave w alone, and inside the band
the output follows the slope the classic model has just after a reversal at w = 0::

    h(v) = g A (ν − w − α (ν − ν_w))        dw = α dν_w − β |dν_w| w − γ dν_w |w|

ε = 0 gives the classic model. ``test_hysteresis.py`` shows both under chatter.

Prandtl-Ishlinskii (play operators with thresholds r_i = i / n of the stroke, i = 0..n−1)::

    h(v) = g A (ν + k Σ_{i≥1} P_{r_i}[ν])     P_r[ν](k) = clip(P_r(k−1), ν(k) − r, ν(k) + r)

Play operators are exactly rate-independent and keep their state under reversals smaller
than their threshold, so chatter below r_1 = A / n does not touch them.

Calibration: α (Bouc-Wen) or k (Prandtl-Ishlinskii) is found so that a quasi-static
full-stroke cycle has the configured hysteresis ratio (docs/architecture.md: the largest gap
between the ascending and descending branches over the output's peak-to-peak), and the gain
g so that the cycle's output peak-to-peak equals its input's: a full-stroke cycle keeps
Eq. 27's average gain. :func:`loop_ratio` is that definition, used here, in the metrics and
in the tests.
"""

import functools
import math
from dataclasses import dataclass
from typing import Callable, Tuple

import numpy as np
from scipy.optimize import brentq

from pos_common.ordered import row_sums
from pos_common.param_spec import parameter_fields
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.parameters import HYSTERESIS_MODELS, MAX_HYSTERESIS_RATIO, PARAMETERS
from pos_stage_model.hysteresis_ratio import loop_ratio

__all__ = ['HYSTERESIS_MODELS', 'HysteresisConfig', 'make_hysteresis', 'bouc_wen_state',
           'cycle_input', 'NoHysteresis', 'BoucWen', 'PrandtlIshlinskii',
           'MAX_HYSTERESIS_RATIO', 'calibration']


_CALIBRATION_POINTS_PER_HALF_CYCLE = 400


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, error=StageConfigError, names={
    'model': 'hysteresis_model', 'ratio': 'hysteresis_ratio', 'bouc_wen_beta': 'bouc_wen.beta',
    'bouc_wen_gamma': 'bouc_wen.gamma',
    'bouc_wen_reversal_deadband_v': 'bouc_wen.reversal_deadband_v',
    'pi_operators': 'prandtl_ishlinskii.operators'})
class HysteresisConfig:
    """Stack hysteresis settings.

    Defaults and ranges come from the parameters ``hysteresis_*``, ``bouc_wen.*`` and
    ``prandtl_ishlinskii.*`` (:mod:`pos_plant_sim.parameters`).

    Attributes
    ----------
    model : str
        One of ``HYSTERESIS_MODELS``.
    ratio : float in [0, MAX_HYSTERESIS_RATIO]
        Hysteresis ratio of a quasi-static full-stroke cycle (dimensionless).
    bouc_wen_beta, bouc_wen_gamma : float
        Bouc-Wen shape per unit of normalised stroke; β > |γ| keeps the loop closed.
    bouc_wen_reversal_deadband_v : float >= 0
        Half-width of the play operator in front of w's evolution [V of stack voltage].
    pi_operators : int >= 2
        Number of play operators of Prandtl-Ishlinskii, including the linear one.
    """

    model: str
    ratio: float
    bouc_wen_beta: float
    bouc_wen_gamma: float
    bouc_wen_reversal_deadband_v: float
    pi_operators: int

    def __post_init__(self):
        if not self.bouc_wen_beta > abs(self.bouc_wen_gamma):
            raise StageConfigError(
                f'bouc_wen beta = {self.bouc_wen_beta!r}, gamma = {self.bouc_wen_gamma!r}: '
                'need beta > |gamma|')


def cycle_input(amplitude: float, cycles: int = 2,
                points_per_half_cycle: int = _CALIBRATION_POINTS_PER_HALF_CYCLE) -> np.ndarray:
    """Triangle 0 → +a → −a → … → +a (``cycles`` full cycles after the first rise)."""
    rise = np.linspace(0.0, amplitude, points_per_half_cycle // 2 + 1)
    down = np.linspace(amplitude, -amplitude, points_per_half_cycle + 1)[1:]
    up = np.linspace(-amplitude, amplitude, points_per_half_cycle + 1)[1:]
    return np.concatenate([rise] + [np.concatenate([down, up])] * cycles)


class NoHysteresis:
    """h(v) = v."""

    layout = ''

    def __init__(self, stacks: int = 4):
        self.stacks = stacks

    def apply(self, v: np.ndarray) -> np.ndarray:
        return np.array(v, dtype=float)

    @property
    def state(self) -> np.ndarray:
        return np.zeros(0)


class BoucWen:
    """Bouc-Wen per stack (see module docstring); centred stack voltage in and out [V]."""

    def __init__(self, stroke_v: float, alpha: float, beta: float, gamma: float,
                 deadband_v: float, gain: float = 1.0, stacks: int = 4):
        self.stroke_v = stroke_v
        self.alpha, self.beta, self.gamma = alpha, beta, gamma
        self.deadband = deadband_v / stroke_v
        self.gain = gain
        self.w = np.zeros(stacks)
        self.nu_w = np.zeros(stacks)      # input seen by w (after the dead band)
        self.layout = f'bouc_wen:w[{stacks}],nu_w[{stacks}]'

    @property
    def state(self) -> np.ndarray:
        return np.concatenate([self.w, self.nu_w])

    def apply(self, v: np.ndarray) -> np.ndarray:
        nu = np.asarray(v, dtype=float) / self.stroke_v
        target = np.clip(self.nu_w, nu - self.deadband, nu + self.deadband)
        total = target - self.nu_w
        self.w = np.array([bouc_wen_state(float(w), float(change), self.alpha, self.beta,
                                          self.gamma)
                           for w, change in zip(self.w, total, strict=True)])
        self.nu_w = target
        # Inside the dead band the stack follows the slope classic Bouc-Wen has just after
        # a reversal at w = 0, 1 − α, rather than the anhysteretic slope 1.
        return self.gain * self.stroke_v * (nu - self.w - self.alpha * (nu - self.nu_w))


def bouc_wen_state(w: float, change: float, alpha: float, beta: float, gamma: float) -> float:
    """Bouc-Wen's w after its input moved by ``change`` (normalised), exactly.

    dw/d|ν| = sα − κ w with s = sgn(dν) and κ = β + γ s sgn(w) (> 0, since β > |γ|) has the
    exact solution w = w∞ + (w0 − w∞) exp(−κ |Δν|), w∞ = sα/κ, while sgn(w) holds. w runs
    towards w∞, whose sign is s; so sgn(w) changes at most once, when w starts on the other
    side: it reaches 0 after |Δν|* = ln((w0 − w∞)/(−w∞)) / κ, and runs on from 0 with
    κ = β + γ. At most two segments, with no step-size error. (w0 = 0 counts as the side of
    s.) The compiled plant (:mod:`pos_plant_sim.kernels`) repeats this arithmetic.
    """
    if change == 0.0:
        return w
    s = 1.0 if change > 0.0 else -1.0
    size = abs(change)
    side = s if w == 0.0 else (1.0 if w > 0.0 else -1.0)
    kappa = beta + gamma * s * side
    w_inf = s * alpha / kappa
    if side != s and w_inf != 0.0:
        to_zero = math.log((w - w_inf) / (0.0 - w_inf)) / kappa
        if to_zero < size:
            kappa = beta + gamma
            w_inf = s * alpha / kappa
            return w_inf + (0.0 - w_inf) * math.exp(-kappa * (size - to_zero))
    return w_inf + (w - w_inf) * math.exp(-kappa * size)


class PrandtlIshlinskii:
    """Prandtl-Ishlinskii per stack (see module docstring); centred voltage in and out [V]."""

    def __init__(self, stroke_v: float, operators: int, weight: float, gain: float = 1.0,
                 stacks: int = 4):
        self.stroke_v = stroke_v
        self.thresholds = np.arange(1, operators) / operators
        self.weight = weight
        self.gain = gain
        self.z = np.zeros((stacks, operators - 1))
        self.layout = f'prandtl_ishlinskii:z[{stacks}x{operators - 1}]'

    @property
    def state(self) -> np.ndarray:
        return self.z.ravel().copy()

    def apply(self, v: np.ndarray) -> np.ndarray:
        nu = np.asarray(v, dtype=float)[:, None] / self.stroke_v
        np.clip(self.z, nu - self.thresholds, nu + self.thresholds, out=self.z)
        return self.gain * self.stroke_v * (nu[:, 0] + self.weight * row_sums(self.z))


def _full_stroke_response(build: Callable[[float], object], parameter: float,
                          stroke_v: float) -> Tuple[np.ndarray, np.ndarray]:
    # The compiled kernel, the same numbers as model.apply point by point (imported here:
    # the kernels' module builds on this one).
    from pos_plant_sim.kernels import hysteresis_response
    v = cycle_input(stroke_v)
    out = hysteresis_response(build(parameter), v)
    last = slice(len(v) - 2 * _CALIBRATION_POINTS_PER_HALF_CYCLE - 1, None)
    return v[last], out[last]


def _calibrate(build: Callable[[float, float], object], ratio: float, stroke_v: float,
               upper: float) -> Tuple[float, float]:
    """(shape parameter giving ``ratio``, gain normalising the full-stroke peak-to-peak)."""
    def ratio_at(parameter):
        x, y = _full_stroke_response(lambda p: build(p, 1.0), parameter, stroke_v)
        return loop_ratio(x, y)[1]

    if ratio == 0:
        parameter = 0.0
    else:
        reachable = ratio_at(upper)
        if reachable < ratio:
            raise StageConfigError(f'hysteresis ratio = {ratio:g}: beyond what this model '
                                   f'reaches with its shape parameters ({reachable:.3f})')
        parameter = brentq(lambda p: ratio_at(p) - ratio, 0.0, upper, xtol=1e-12)
    x, y = _full_stroke_response(lambda p: build(p, 1.0), parameter, stroke_v)
    return parameter, float((x.max() - x.min()) / (y.max() - y.min()))


@functools.lru_cache(maxsize=32)
def calibration(config: HysteresisConfig, stroke_v: float) -> Tuple[float, float]:
    """(α or k, gain g) of ``config`` for a full stroke of ±``stroke_v`` [V] (cached)."""
    if config.model == 'bouc_wen':
        return _calibrate(lambda alpha, gain: _bouc_wen(config, stroke_v, alpha, gain, 1),
                          config.ratio, stroke_v, upper=config.bouc_wen_beta * 2.0)
    return _calibrate(lambda weight, gain: _prandtl_ishlinskii(config, stroke_v, weight,
                                                               gain, 1),
                      config.ratio, stroke_v, upper=1e3)


def _bouc_wen(config, stroke_v, alpha, gain, stacks):
    return BoucWen(stroke_v, alpha, config.bouc_wen_beta, config.bouc_wen_gamma,
                   config.bouc_wen_reversal_deadband_v, gain, stacks)


def _prandtl_ishlinskii(config, stroke_v, weight, gain, stacks):
    return PrandtlIshlinskii(stroke_v, config.pi_operators, weight, gain, stacks)


def make_hysteresis(config: HysteresisConfig, stroke_v: float, stacks: int = 4):
    """Build the calibrated model of ``config`` for a full stroke of ±``stroke_v`` [V].

    Raises
    ------
    StageConfigError
        The ratio is beyond what the model's shape parameters can reach.
    """
    if config.model == 'none':
        return NoHysteresis(stacks)
    parameter, gain = calibration(config, float(stroke_v))
    if config.model == 'bouc_wen':
        return _bouc_wen(config, stroke_v, parameter, gain, stacks)
    return _prandtl_ishlinskii(config, stroke_v, parameter, gain, stacks)

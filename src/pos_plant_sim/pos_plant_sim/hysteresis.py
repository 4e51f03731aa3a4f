"""Rate-independent hysteresis of the PZT stacks: Bouc-Wen and Prandtl-Ishlinskii.

Every model maps the *centred* stack voltage v = V − V_bias [V] of each of the four stacks
to an effective centred voltage h(v) [V] (what the stack's elongation corresponds to), so that
without hysteresis h(v) = v and the drive chain is exactly Eq. 27. Inputs are normalised by
the full stroke A = G_amp · u_limit (50 V: u from −5 to +5 V gives v from −50 to +50 V),
ν = v / A.

Bouc-Wen (first order, n = 1; Low & Guo's form for piezo actuators)::

    h(v) = g A (ν − w)        dw = α dν − β |dν| w − γ dν |w|

Rate-independent because w moves only with dν. Each step integrates it exactly
(:func:`~pos_plant_sim.kernels.bouc_wen_state`: the ODE is linear in w while sgn w and sgn
dν hold, and within a step sgn w changes at most once, at a point found in closed form).
Small fast reversals drain w (docs/stage.md, "Chatter"); ``reversal_deadband_v`` (half-width
ε) feeds w through a play operator, ν_w = P_ε[ν] (ε = 0: the classic model)::

    h(v) = g A (ν − w − α (ν − ν_w))        dw = α dν_w − β |dν_w| w − γ dν_w |w|

``test_hysteresis.py`` shows both under chatter.

Prandtl-Ishlinskii (play operators with thresholds r_i = i / n of the stroke, i = 0..n−1)::

    h(v) = g A (ν + k Σ_{i≥1} P_{r_i}[ν])     P_r[ν](k) = clip(P_r(k−1), ν(k) − r, ν(k) + r)

Play operators are exactly rate-independent and keep their state under reversals smaller
than their threshold, so chatter below r_1 = A / n does not touch them.

Calibration: α (Bouc-Wen) or k (Prandtl-Ishlinskii) so that a quasi-static full-stroke
cycle has the configured hysteresis ratio (:func:`loop_ratio`, the one definition: the
largest gap between the branches over the output's peak-to-peak), and g so that the cycle's
output peak-to-peak equals its input's (a full-stroke cycle keeps Eq. 27's average gain).
"""

import functools
from dataclasses import dataclass
from typing import Callable, Tuple

import numpy as np
from scipy.optimize import brentq

from pos_common.param_spec import parameter_fields
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.kernels import HYSTERESIS, hysteresis_sequence
from pos_plant_sim.parameters import HYSTERESIS_MODELS, MAX_HYSTERESIS_RATIO, PARAMETERS
from pos_stage_model.hysteresis_ratio import loop_ratio

__all__ = ['HYSTERESIS_MODELS', 'HysteresisConfig', 'Hysteresis', 'make_hysteresis', 'calibration',
           'hysteresis_response', 'cycle_input', 'loop_ratio', 'MAX_HYSTERESIS_RATIO']

_CALIBRATION_POINTS_PER_HALF_CYCLE = 400


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, error=StageConfigError, names={
    'model': 'hysteresis_model', 'ratio': 'hysteresis_ratio', 'bouc_wen_beta': 'bouc_wen.beta',
    'bouc_wen_gamma': 'bouc_wen.gamma',
    'bouc_wen_reversal_deadband_v': 'bouc_wen.reversal_deadband_v',
    'pi_operators': 'prandtl_ishlinskii.operators'})
class HysteresisConfig:
    """Stack hysteresis settings: the parameters ``hysteresis_*``, ``bouc_wen.*`` and
    ``prandtl_ishlinskii.*`` (meaning, default and range: :mod:`pos_plant_sim.parameters`);
    β > |γ| keeps Bouc-Wen's loop closed."""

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


@dataclass(frozen=True)
class Hysteresis:
    """A calibrated hysteresis model of the stacks (see module docstring): full stroke A
    [V], gain g, Bouc-Wen's α, β, γ and dead band ε / A, Prandtl-Ishlinskii's n and k (the
    fields of the other model 0)."""

    model: str
    stroke_v: float
    gain: float = 1.0
    alpha: float = 0.0
    beta: float = 0.0
    gamma: float = 0.0
    deadband: float = 0.0
    operators: int = 0
    weight: float = 0.0

    @property
    def thresholds(self) -> np.ndarray:
        """Prandtl-Ishlinskii's r_i = i / n, i = 1..n−1 (normalised)."""
        return np.arange(1, self.operators) / self.operators

    @property
    def layout(self) -> str:
        """Names of the four stacks' state (the recording's ``hysteresis_layout``)."""
        return {'bouc_wen': 'bouc_wen:w[4],nu_w[4]', 'none': '',
                'prandtl_ishlinskii': f'prandtl_ishlinskii:z[4x{self.operators - 1}]'}[self.model]

    def initial_state(self) -> np.ndarray:
        """The four stacks' state at rest, flat in ``layout`` order."""
        return np.zeros({'bouc_wen': 8, 'none': 0}.get(self.model, 4 * (self.operators - 1)))

    def kernel_settings(self) -> Tuple[np.ndarray, np.ndarray]:
        """(HYSTERESIS record (1,), thresholds) for the kernels."""
        record = np.zeros(1, dtype=HYSTERESIS)
        record[0] = (HYSTERESIS_MODELS.index(self.model), max(self.operators - 1, 0),
                     self.stroke_v, self.gain, self.alpha, self.beta, self.gamma, self.deadband,
                     self.weight)
        thresholds = self.thresholds if self.model == 'prandtl_ishlinskii' else np.zeros(1)
        return record, thresholds


def hysteresis_response(model: Hysteresis, v_volts: np.ndarray) -> np.ndarray:
    """The output h [V] of ``model`` from rest over the centred voltages ``v_volts`` [V]
    (the plant's kernel, the four stacks driven alike): what calibrating a model costs."""
    record, thresholds = model.kernel_settings()
    out = np.empty(len(v_volts))
    hysteresis_sequence(np.asarray(v_volts, dtype=float), model.initial_state(), thresholds,
                        record, out)
    return out


def _full_stroke_response(model: Hysteresis) -> Tuple[np.ndarray, np.ndarray]:
    v = cycle_input(model.stroke_v)
    out = hysteresis_response(model, v)
    last = slice(len(v) - 2 * _CALIBRATION_POINTS_PER_HALF_CYCLE - 1, None)
    return v[last], out[last]


def _calibrate(build: Callable[[float], Hysteresis], ratio: float,
               upper: float) -> Tuple[float, float]:
    """(shape parameter giving ``ratio``, gain normalising the full-stroke peak-to-peak)."""
    def ratio_at(parameter):
        return loop_ratio(*_full_stroke_response(build(parameter)))[1]

    if ratio == 0:
        parameter = 0.0
    else:
        reachable = ratio_at(upper)
        if reachable < ratio:
            raise StageConfigError(f'hysteresis ratio = {ratio:g}: beyond what this model '
                                   f'reaches with its shape parameters ({reachable:.3f})')
        parameter = brentq(lambda p: ratio_at(p) - ratio, 0.0, upper, xtol=1e-12)
    x, y = _full_stroke_response(build(parameter))
    return parameter, float((x.max() - x.min()) / (y.max() - y.min()))


def _model(config: HysteresisConfig, stroke_v: float, parameter: float,
           gain: float) -> Hysteresis:
    if config.model == 'bouc_wen':
        return Hysteresis('bouc_wen', stroke_v, gain, alpha=parameter,
                          beta=config.bouc_wen_beta, gamma=config.bouc_wen_gamma,
                          deadband=config.bouc_wen_reversal_deadband_v / stroke_v)
    return Hysteresis('prandtl_ishlinskii', stroke_v, gain, operators=config.pi_operators,
                      weight=parameter)


@functools.lru_cache(maxsize=32)
def calibration(config: HysteresisConfig, stroke_v: float) -> Tuple[float, float]:
    """(α or k, gain g) of ``config`` for a full stroke of ±``stroke_v`` [V] (cached)."""
    upper = config.bouc_wen_beta * 2.0 if config.model == 'bouc_wen' else 1e3
    return _calibrate(lambda parameter: _model(config, stroke_v, parameter, 1.0),
                      config.ratio, upper)


def make_hysteresis(config: HysteresisConfig, stroke_v: float) -> Hysteresis:
    """The calibrated model of ``config`` for a full stroke of ±``stroke_v`` [V].

    Raises
    ------
    StageConfigError
        The ratio is beyond what the model's shape parameters can reach.
    """
    if config.model == 'none':
        return Hysteresis('none', float(stroke_v))
    parameter, gain = calibration(config, float(stroke_v))
    return _model(config, float(stroke_v), parameter, gain)

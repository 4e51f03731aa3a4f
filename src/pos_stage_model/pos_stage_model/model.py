"""The stage's identified dynamics: Eq. 27 of Shao et al. (2020), its exact ZOH, the loaded stage.

Eq. 27, control signal u [V] to tilt [µrad]::

    Gxx(s) = 4.788e9 / (s² + 71.38 s + 1.99e7)
    Gxy(s) = 6.838e7 / (s² + 79.78 s + 1.94e7)
    Gyx(s) = 5.681e7 / (s² + 88.72 s + 1.97e7)
    Gyy(s) = 4.585e9 / (s² + 70.67 s + 1.951e7)

    [θx, θy]ᵀ = G(s) [ux, uy]ᵀ

The suite discretises this at full precision: the exact zero-order hold of each second-order
path in closed form (:func:`path_zoh`, scalar ``math`` only), so that the plant's and the
controllers' starting numbers are the same on every CPU (a matrix exponential calls BLAS,
whose kernels, chosen by CPU, round differently in the last bits; an adaptive loop near its
edge of stability amplifies that into a different outcome). ``scipy.linalg.expm`` of the
augmented matrix stays the tests' independent check. Eq. 28 as printed differs from the
exact ZOH in several coefficients (see ``EQ28_PRINTED`` and the paper digest), so it is kept
only as a cross-check.

Loaded antenna: the 970 g antenna lowers the tilt modes to about 87 Hz (the paper's FEA).
Its inertia multiplies the stage's by s⁻² with s = f_loaded / f_xx (710 Hz), so every path
keeps its damping ratio and DC gain: a0 → s² a0, a1 → s a1, gain → s² gain
(:func:`loaded_model`).

All quantities here are SI (rad, V, s) unless a name says µrad. This package is ROS-free and
below every other package of the suite: the plant, the controllers, the analysis and the
tools share it, and nothing else computes these.
"""

import math
from dataclasses import dataclass
from typing import Dict, Tuple

import numpy as np

from pos_stage_model.errors import StageModelError
from pos_stage_model.perturbation import perturb_last_bits
from pos_stage_model.units import URAD

__all__ = [
    'PATHS', 'SecondOrderPath', 'EQ27_PATHS_URAD', 'EQ28_PRINTED', 'STAGE_RANGE_RAD',
    'LOADED_FREQUENCY_HZ', 'ContinuousStageModel', 'DiscreteStageModel', 'eq27_model',
    'path_zoh', 'path_zoh_delayed', 'split_delay', 'discretize', 'path_zoh_coefficients',
    'delayed_path_coefficients',
    'loaded_model', 'scaled_model', 'PathScales', 'random_path_scales',
]

PATHS = ('xx', 'xy', 'yx', 'yy')
"""Path names: output axis then input axis (Gxy: input uy to output θx)."""


@dataclass(frozen=True)
class SecondOrderPath:
    """One path ``gain / (s² + a1 s + a0)``; units of gain follow the model's."""

    gain: float
    a1: float
    a0: float

    @property
    def natural_frequency_hz(self) -> float:
        return float(np.sqrt(self.a0) / (2 * np.pi))

    @property
    def damping_ratio(self) -> float:
        return float(self.a1 / (2 * np.sqrt(self.a0)))

    @property
    def dc_gain(self) -> float:
        return self.gain / self.a0


EQ27_PATHS_URAD: Dict[str, SecondOrderPath] = {
    'xx': SecondOrderPath(4.788e9, 71.38, 1.99e7),
    'xy': SecondOrderPath(6.838e7, 79.78, 1.94e7),
    'yx': SecondOrderPath(5.681e7, 88.72, 1.97e7),
    'yy': SecondOrderPath(4.585e9, 70.67, 1.951e7),
}
"""Eq. 27 as printed: gains in µrad/(V·s²)."""

EQ28_PRINTED: Dict[str, Tuple[Tuple[float, float], Tuple[float, float]]] = {
    'xx': ((23.49, 23.43), (-1.798, 0.991)),
    'xy': ((0.3355, 0.3347), (-1.801, 0.992)),
    'yx': ((0.2766, 0.2778), (-1.798, 0.991)),
    'yy': ((22.5, 22.45), (-1.802, 0.993)),
}
"""Eq. 28 as printed: ((b1, b2), (a1, a2)) of (b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²), µrad/V."""

STAGE_RANGE_RAD = (1.21e-3, 1.19e-3)
"""Measured tilt range of the stage about x and y (the paper's ±1.21 / ±1.19 mrad) [rad]."""

LOADED_FREQUENCY_HZ = 87.0
"""Tilt-mode frequency with the 970 g antenna mounted (the paper's FEA) [Hz]."""


@dataclass(frozen=True)
class ContinuousStageModel:
    """Continuous state-space form of a 2×2 matrix of second-order paths.

    State per path p: [y_p, ẏ_p] (its contribution to an output tilt [rad] and its rate
    [rad/s]), stacked in ``PATHS`` order, so x ∈ R⁸::

        ẋ = A x + B u,   θ = C x,   ω = C_rate x

    Attributes
    ----------
    paths : dict of SecondOrderPath
        Gains in rad/(V·s²).
    """

    paths: Dict[str, SecondOrderPath]

    def matrices(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return (A, B, C, C_rate) with shapes (8, 8), (8, 2), (2, 8), (2, 8)."""
        a = np.zeros((8, 8))
        b = np.zeros((8, 2))
        c = np.zeros((2, 8))
        c_rate = np.zeros((2, 8))
        for index, name in enumerate(PATHS):
            path = self.paths[name]
            row = 0 if name[0] == 'x' else 1
            column = 0 if name[1] == 'x' else 1
            i = 2 * index
            a[i, i + 1] = 1.0
            a[i + 1, i] = -path.a0
            a[i + 1, i + 1] = -path.a1
            b[i + 1, column] = path.gain
            c[row, i] = 1.0
            c_rate[row, i + 1] = 1.0
        return a, b, c, c_rate


@dataclass(frozen=True)
class DiscreteStageModel:
    """ZOH-discretised stage: x(k+1) = Ad x(k) + Bd u(k), θ(k) = C x(k), ω(k) = C_rate x(k).

    With an input delay of a fraction τ of the period (:func:`discretize`'s
    ``input_delay_s``), the input changes τ into the step: x(k+1) = Ad x(k) + Bd u(k) +
    Bd_late u(k − 1), Bd = Γ(Ts − τ) and Bd_late = e^{A(Ts − τ)} Γ(τ), Γ(t) = ∫₀ᵗ e^{Aσ} dσ B
    (:func:`path_zoh_delayed`); without one Bd_late is zero.

    Attributes
    ----------
    ad, bd, c, c_rate, bd_late : ndarray
        Shapes (8, 8), (8, 2), (2, 8), (2, 8), (8, 2); tilt in rad, u in V.
    sample_period_s : float
        Ts [s].
    input_delay_s : float
        τ [s], in [0, Ts).
    """

    ad: np.ndarray
    bd: np.ndarray
    c: np.ndarray
    c_rate: np.ndarray
    sample_period_s: float
    bd_late: np.ndarray = None
    input_delay_s: float = 0.0

    def __post_init__(self):
        if self.bd_late is None:
            object.__setattr__(self, 'bd_late', np.zeros_like(self.bd))


def eq27_model(gain_scale: float = URAD) -> ContinuousStageModel:
    """Eq. 27 with gains converted by ``gain_scale`` (default µrad → rad)."""
    return ContinuousStageModel({
        name: SecondOrderPath(path.gain * gain_scale, path.a1, path.a0)
        for name, path in EQ27_PATHS_URAD.items()})


def path_zoh(path: SecondOrderPath, sample_period_s: float
             ) -> Tuple[Tuple[Tuple[float, float], Tuple[float, float]], Tuple[float, float]]:
    """Exact zero-order hold of one path ``gain / (s² + a1 s + a0)``, in closed form.

    State [y, ẏ]; with σ = a1/2, ω² = a0 and T = Ts, e^{AT} = e^{−σT} [[c + σ s, s],
    [−ω² s, c − σ s]] where, for ω² > σ² (every path of the stage: ζ < 0.1), ω_d = √(ω² − σ²),
    c = cos ω_d T and s = sin(ω_d T) / ω_d (cosh and sinh over √(σ² − ω²) when overdamped;
    c = 1, s = T when critically damped). The input column is ∫₀ᵀ e^{Aτ} dτ [0, gain]ᵀ =
    gain [(1 − e^{−σT}(c + σ s)) / ω², e^{−σT} s].

    Only ``math`` (correctly rounded IEEE arithmetic and glibc's exp, sin, cos): no BLAS, so
    the same on every CPU.

    Returns
    -------
    (ad, bd) : ((ad00, ad01), (ad10, ad11)) and (bd0, bd1), in the path's units.
    """
    t = float(sample_period_s)
    sigma = 0.5 * path.a1
    omega2 = float(path.a0)
    discriminant = omega2 - sigma * sigma
    if discriminant > 0.0:
        damped = math.sqrt(discriminant)
        c, s = math.cos(damped * t), math.sin(damped * t) / damped
    elif discriminant < 0.0:
        rate = math.sqrt(-discriminant)
        c, s = math.cosh(rate * t), math.sinh(rate * t) / rate
    else:
        c, s = 1.0, t
    decay = math.exp(-sigma * t)
    ad = ((decay * (c + sigma * s), decay * s),
          (decay * (-omega2 * s), decay * (c - sigma * s)))
    bd = (path.gain * (1.0 - decay * (c + sigma * s)) / omega2, path.gain * (decay * s))
    return ad, bd


def path_zoh_delayed(path: SecondOrderPath, sample_period_s: float, delay_s: float
                     ) -> Tuple[Tuple[Tuple[float, float], Tuple[float, float]],
                                Tuple[float, float], Tuple[float, float]]:
    """Exact ZOH of one path whose input changes ``delay_s`` = τ ∈ [0, Ts) into the step
    (held at the previous value until then): y over the step is driven by u(k − 1) on
    [0, τ) and u(k) on [τ, Ts), so x(k+1) = Ad x(k) + b u(k) + b_late u(k − 1) with
    b = Γ(Ts − τ) and b_late = e^{A(Ts − τ)} Γ(τ) (Γ(t) = ∫₀ᵗ e^{Aσ} dσ B; b + b_late = Γ(Ts)).
    Closed forms of :func:`path_zoh` at Ts, Ts − τ and τ; scalar ``math`` only.

    Returns
    -------
    (ad, b, b_late) in the path's units; at τ = 0, :func:`path_zoh`'s (ad, bd) and (0, 0).
    """
    ad, bd = path_zoh(path, sample_period_s)
    if delay_s == 0.0:
        return ad, bd, (0.0, 0.0)
    ((e00, e01), (e10, e11)), now = path_zoh(path, sample_period_s - delay_s)
    g0, g1 = path_zoh(path, delay_s)[1]
    return ad, now, (e00 * g0 + e01 * g1, e10 * g0 + e11 * g1)


def split_delay(delay_s: float, sample_period_s: float) -> Tuple[int, float]:
    """A delay [s] as (whole periods n, the fraction τ [s] in [0, Ts)). A delay within 1e-9
    of a period of a whole number counts as whole (3e-4 / 1e-4 is 2.9999999999999996)."""
    periods = delay_s / sample_period_s
    whole = round(periods)
    if abs(periods - whole) < 1e-9:
        return int(whole), 0.0
    whole = math.floor(periods)
    return int(whole), delay_s - whole * sample_period_s


def discretize(model: ContinuousStageModel, sample_period_s: float,
               input_delay_s: float = 0.0) -> DiscreteStageModel:
    """ZOH-discretise a continuous stage model at Ts = ``sample_period_s`` [s], path by path
    (:func:`path_zoh`; the 8-state matrices are block diagonal in ``PATHS`` order), the input
    delayed by ``input_delay_s`` = τ ∈ [0, Ts) within the step (:func:`path_zoh_delayed`;
    whole periods of delay are the caller's: a line of past inputs).

    Under ``POS_PERTURB_LAST_BITS`` (:mod:`pos_stage_model.perturbation`) Ad and Bd are
    perturbed by that relative amount, as another CPU's rounding would.
    """
    if not 0.0 <= input_delay_s < sample_period_s:
        raise StageModelError(f'input_delay_s = {input_delay_s!r}: must be in [0, Ts = '
                              f'{sample_period_s!r}) s')
    _, _, c, c_rate = model.matrices()
    ad = np.zeros((8, 8))
    bd = np.zeros((8, 2))
    bd_late = np.zeros((8, 2))
    for index, name in enumerate(PATHS):
        block, column, late = path_zoh_delayed(model.paths[name], sample_period_s,
                                               input_delay_s)
        i, j = 2 * index, 0 if name[1] == 'x' else 1
        ad[i:i + 2, i:i + 2] = block
        bd[i:i + 2, j] = column
        bd_late[i:i + 2, j] = late
    return DiscreteStageModel(perturb_last_bits(ad, 'plant.ad'), perturb_last_bits(bd, 'plant.bd'),
                              c, c_rate, sample_period_s,
                              perturb_last_bits(bd_late, 'plant.bd_late'), input_delay_s)


def path_zoh_coefficients(path: SecondOrderPath, sample_period_s: float
                          ) -> Tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of one path as (b, a) with b = [b1, b2], a = [1, a1, a2].

    The discrete transfer function is (b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²), the form
    Eq. 28 prints: a1 = −trace(Ad), a2 = det(Ad), and the numerator from the Markov
    parameters h1 = C Bd, h2 = C Ad Bd (C = [1, 0]) of :func:`path_zoh`.
    """
    ((a00, a01), (a10, a11)), (b0, b1) = path_zoh(path, sample_period_s)
    den = np.array([1.0, -(a00 + a11), a00 * a11 - a01 * a10])
    h1 = b0
    h2 = a00 * b0 + a01 * b1
    num = np.array([h1, h2 + den[1] * h1])
    return num, den


def delayed_path_coefficients(path: SecondOrderPath, sample_period_s: float, delay_s: float
                              ) -> Tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of one path whose input is ``delay_s`` [s] late, as (b, a): the output
    θ(k) = Σ b[i] u(k − 1 − i) − a[1] θ(k − 1) − a[2] θ(k − 2), b[0] being z⁻¹'s coefficient.

    The delay's whole periods n shift b by n samples; its fraction τ (:func:`split_delay`)
    adds the late input's column (:func:`path_zoh_delayed`), one sample further back. At
    ``delay_s`` = 0 it is :func:`path_zoh_coefficients`'s (b, a). ``delay_s`` ≥ 0.
    """
    periods, fraction_s = split_delay(delay_s, sample_period_s)
    ((a00, a01), (a10, a11)), now, late = path_zoh_delayed(path, sample_period_s, fraction_s)
    den = np.array([1.0, -(a00 + a11), a00 * a11 - a01 * a10])

    def markov(column):        # z⁻¹ and z⁻² coefficients of C (zI − Ad)⁻¹ column
        h1, h2 = column[0], a00 * column[0] + a01 * column[1]
        return np.array([h1, h2 + den[1] * h1])

    num = np.zeros(periods + 3)
    num[periods:periods + 2] += markov(now)
    num[periods + 1:periods + 3] += markov(late)
    return (num if fraction_s else num[:periods + 2]), den


def loaded_model(unloaded: ContinuousStageModel, frequency_hz: float) -> ContinuousStageModel:
    """Scale every path's natural frequency by f / f_xx, keeping ζ and DC gain.

    ``frequency_hz`` [Hz] is the loaded xx path's natural frequency (the FEA's 87 Hz is
    ``LOADED_FREQUENCY_HZ``).

    Raises
    ------
    StageModelError
        ``frequency_hz`` is not a positive number.
    """
    if not frequency_hz > 0:
        raise StageModelError(f'loaded frequency_hz = {frequency_hz!r}: must be > 0 Hz')
    scale = frequency_hz / unloaded.paths['xx'].natural_frequency_hz
    return ContinuousStageModel({
        name: SecondOrderPath(p.gain * scale**2, p.a1 * scale, p.a0 * scale**2)
        for name, p in unloaded.paths.items()})


@dataclass(frozen=True)
class PathScales:
    """Factors on each path's DC gain, natural frequency and damping ratio (``PATHS`` order).

    A real stage differs from Eq. 27; these say by how much. 1 everywhere is Eq. 27.
    """

    gain: Tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    frequency: Tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    damping: Tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self):
        for kind in ('gain', 'frequency', 'damping'):
            values = getattr(self, kind)
            if len(values) != len(PATHS) or not all(np.isfinite(v) and v > 0 for v in values):
                raise StageModelError(
                    f'path {kind} scales = {list(values)!r}: must be {len(PATHS)} positive '
                    f'factors, one per path {", ".join(PATHS)}')

    def times(self, other: 'PathScales') -> 'PathScales':
        """These factors multiplied, path by path, by ``other``'s."""
        return PathScales(*(tuple(float(a * b) for a, b in zip(getattr(self, k),
                                                               getattr(other, k), strict=True))
                            for k in ('gain', 'frequency', 'damping')))


def random_path_scales(percent: float, rng: np.random.Generator) -> PathScales:
    """Every factor drawn uniformly in [1 − p/100, 1 + p/100] (12 draws, gain then frequency
    then damping, each in ``PATHS`` order), ``percent`` = p in [0, 100)."""
    if not 0 <= percent < 100:
        raise StageModelError(f'perturbation percent = {percent!r}: must be in [0, 100)')
    draws = 1.0 + percent / 100.0 * rng.uniform(-1.0, 1.0, size=(3, len(PATHS)))
    return PathScales(*(tuple(float(v) for v in row) for row in draws))


def scaled_model(model: ContinuousStageModel, scales: PathScales) -> ContinuousStageModel:
    """Each path with its DC gain, natural frequency and damping ratio multiplied.

    With ω' = f ω, ζ' = d ζ and DC' = g DC: a0' = f² a0, a1' = 2 ζ' ω' = f d a1 and
    gain' = DC' a0' = g f² gain.
    """
    paths = {}
    for index, name in enumerate(PATHS):
        p = model.paths[name]
        g, f, d = scales.gain[index], scales.frequency[index], scales.damping[index]
        paths[name] = SecondOrderPath(p.gain * g * f * f, p.a1 * f * d, p.a0 * f * f)
    return ContinuousStageModel(paths)

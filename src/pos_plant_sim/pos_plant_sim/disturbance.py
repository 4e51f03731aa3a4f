"""Base vibration as an equivalent tilt disturbance, added to the stage's tilt (SI).

A pointing stage on a spacecraft sees the bus vibrate: reaction-wheel harmonics (a few
sinusoids) and broadband structural noise. Both enter here as an equivalent tilt d(k) [rad]
added to the stage's own tilt, so the true pointing is θ = θ_stage + d and the sensors see it:

    d_axis(k) = Σ_i a_axis,i sin(2π f_i k Ts + φ_axis,i) + n_axis(k)

with phases φ drawn from the seed (then the noise, on the same stream) and n white Gaussian
noise through a 4th-order Butterworth band-pass (``noise_band_hz``), scaled to
``noise_rms_rad`` rms, in blocks of 1024 steps with the filter state carried over. Off by
default (amplitudes and rms 0).
"""

import math
import threading
from collections import deque
from dataclasses import dataclass
from typing import Callable, Iterator, Tuple

import numpy as np

from pos_common.param_spec import parameter_fields
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.parameters import PARAMETERS
from pos_stage_model.units import URAD

__all__ = ['DisturbanceConfig', 'noise_blocks', 'NoiseStream']

_BLOCK_STEPS = 1024


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, prefix='vibration_', error=StageConfigError, names={
    'tone_amplitudes_x_rad': 'vibration_tone_amplitudes_x_urad',
    'tone_amplitudes_y_rad': 'vibration_tone_amplitudes_y_urad',
    'noise_rms_rad': 'vibration_noise_rms_urad'}, scales={
    'tone_amplitudes_x_rad': URAD, 'tone_amplitudes_y_rad': URAD, 'noise_rms_rad': URAD})
class DisturbanceConfig:
    """Base-vibration settings: the parameters ``vibration_*`` (meaning, default and range:
    :mod:`pos_plant_sim.parameters`), amplitudes and rms in rad here (µrad there)."""

    tone_frequencies_hz: Tuple[float, ...]
    tone_amplitudes_x_rad: Tuple[float, ...]
    tone_amplitudes_y_rad: Tuple[float, ...]
    noise_rms_rad: float
    noise_band_hz: Tuple[float, float]

    def __post_init__(self):
        n = len(self.tone_frequencies_hz)
        for name in ('tone_amplitudes_x_rad', 'tone_amplitudes_y_rad'):
            if len(getattr(self, name)) != n:
                raise StageConfigError(
                    f'vibration {name} has {len(getattr(self, name))} values: need one per '
                    f'tone frequency ({n})')
        band = self.noise_band_hz
        if len(band) != 2 or not band[0] < band[1]:
            raise StageConfigError(f'vibration noise_band_hz = {list(band)!r}: need '
                                   '[low, high] with 0 < low < high')

    @property
    def enabled(self) -> bool:
        return (any(self.tone_amplitudes_x_rad) or any(self.tone_amplitudes_y_rad)
                or self.noise_rms_rad > 0)


def noise_blocks(config: DisturbanceConfig, sample_period_s: float,
                 rng: np.random.Generator) -> Iterator[np.ndarray]:
    """The band-limited noise n(k) in blocks of 1024 steps, (1024, 2) [rad] each (the
    filter's state carries over from block to block).

    Raises
    ------
    StageConfigError
        The pass band reaches the Nyquist frequency.
    """
    nyquist = 0.5 / sample_period_s
    if not config.noise_band_hz[1] < nyquist:
        raise StageConfigError(
            f'vibration noise_band_hz = {list(config.noise_band_hz)!r}: the upper edge '
            f'must be below the Nyquist frequency {nyquist:g} Hz')
    # scipy.signal only when the noise is on: importing it takes seconds (it pulls in
    # scipy.stats), which every plant node would pay at its start.
    from scipy import signal
    sos = signal.butter(2, config.noise_band_hz, btype='bandpass', fs=1.0 / sample_period_s,
                        output='sos')
    impulse = np.zeros(int(20.0 / (config.noise_band_hz[0] * sample_period_s)))
    impulse[0] = 1.0
    scale = config.noise_rms_rad / math.sqrt(float(np.sum(signal.sosfilt(sos, impulse) ** 2)))
    zi = np.zeros((2, sos.shape[0], 2))
    while True:
        white = scale * rng.standard_normal((2, _BLOCK_STEPS))
        filtered = np.empty_like(white)
        for axis in range(2):
            filtered[axis], zi[axis] = signal.sosfilt(sos, white[axis], zi=zi[axis])
        yield np.ascontiguousarray(filtered.T)     # rows of steps, as the kernels index


class NoiseStream:
    """A noise drawn in chunks of ``rows`` rows by ``chunk()``, taken whole chunks at a time.

    The values of a stream depend only on their position in it (numpy's Generator fills row
    after row, and the band-pass noise comes in its filter's blocks), so how many chunks are
    taken at a time changes no number. :meth:`fill_ahead`, called from another thread,
    draws the next chunks before they are taken: a real-time loop's executor fills while the
    loop runs, and the loop takes them between two blocks without drawing there (4,096 rows
    of sensor noise, 16,384 normals, took 180 µs warm and 400 µs in the loop's hand-over).
    One lock orders the draws, so the chunks come in the stream's order whoever draws
    them."""

    def __init__(self, chunk: Callable[[], np.ndarray], rows: int):
        self._chunk, self.rows = chunk, int(rows)
        self._ahead: deque = deque()
        self._lock = threading.Lock()

    def take(self, short: int) -> np.ndarray:
        """At least ``short`` (>= 1) rows: the next whole chunks of the stream (those drawn
        ahead first)."""
        count = -(-int(short) // self.rows)
        with self._lock:
            pieces = [self._ahead.popleft() for _ in range(min(count, len(self._ahead)))]
            pieces += [self._chunk() for _ in range(count - len(pieces))]
        return pieces[0] if count == 1 else np.concatenate(pieces)

    def fill_ahead(self, chunks: int = 1) -> None:
        """Draw chunks until ``chunks`` are ready for :meth:`take`."""
        while len(self._ahead) < chunks:
            with self._lock:
                self._ahead.append(self._chunk())

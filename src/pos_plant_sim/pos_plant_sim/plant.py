"""The simulated stage: drive chain → coupled 2×2 dynamics (Eq. 27, exact ZOH) → sensors.

One step of the lockstep loop, with x the 8-state realisation of Eq. 27
(:mod:`pos_stage_model.model`), whose state per path is that path's tilt and tilt rate::

    θ(k)      = C x(k) + d(k)             true tilt [rad], d = base vibration (off by default)
    θ_m(k)    = sensors(θ(k))             measured tilt [rad] (:class:`SensorConfig`)
    u_eff(k)  = drive(u(k))               saturation, amplifier, stacks, hysteresis, creep
    x(k+1)    = Ad x(k) + Bd u_eff(k)
                (a drive delay of n periods and τ: Ad x(k) + Bd u_eff(k−n) + Bd_late u_eff(k−n−1))

θ(k) does not depend on u(k) (Eq. 27 is strictly proper), so the measurement of step k is
available before the command for step k is computed.

Loaded antenna (:func:`pos_stage_model.model.loaded_model`): the plant can switch to the
loaded dynamics at a given step; the state is physical (tilt and tilt rate of each path), so
both stay continuous across the switch.

Randomness comes from one seed, split into independent streams (sensor noise; vibration).
"""

import math
import threading
from dataclasses import dataclass, field
from typing import Any, Dict, Optional

import numpy as np

from pos_common.compiled import BoundEntry
from pos_common.param_spec import parameter_fields, params_file_values
from pos_plant_sim.disturbance import DisturbanceConfig, NoiseStream, noise_blocks
from pos_plant_sim.drive import CreepConfig, DriveConfig, amplifier_steps, creep_lags
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.hysteresis import HysteresisConfig, make_hysteresis
from pos_plant_sim.kernels import (COUNTS, OUTPUTS, SETTINGS, PlantState, plant_advance,
                                   plant_observe, plant_run)
from pos_plant_sim.parameters import NODE_NAME, PARAMETERS
from pos_stage_model.model import (PathScales, discretize, loaded_model, random_path_scales,
                                   scaled_model, split_delay)
from pos_stage_model.model_file import nominal_stage
from pos_stage_model.errors import StageModelError
from pos_stage_model.units import URAD

__all__ = ['PlantConfig', 'AntennaConfig', 'SensorConfig', 'SENSOR_LAYOUT', 'StagePlant',
           'PlantOutputs', 'plant_config', 'plant_config_from_file', 'load_switch_text']


SENSOR_LAYOUT = 'x_a,x_b,y_a,y_b'


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, prefix='sensor_', error=StageConfigError)
class SensorConfig:
    """The differential sensors (the parameters ``sensor_*``: meaning, units, default and
    range in :mod:`pos_plant_sim.parameters`), two per axis at ±L/2 from the pivot. A tilt θ
    moves the plate under sensor A (at −L/2) by −(L/2) sin θ and under B by +(L/2) sin θ::

        d_a = d0 + (L/2) sin θ + n_a      d_b = d0 − (L/2) sin θ + n_b

    n white Gaussian reading noise (rms σ, seeded), each reading then quantised to the
    resolution q and optionally delayed by whole samples (the first steps see the plate at
    rest); θ_m = asin((d_a − d_b) / L), independent of d0 and of a common (piston) motion.
    Tilt noise: √2 σ / L rms (plus √2 q / (√12 L) from quantisation when q ≫ 0).
    """

    baseline_m: float
    standoff_m: float
    noise_rms_m: float
    quantization_m: float
    delay_steps: int

    @property
    def tilt_noise_rms_rad(self) -> float:
        """Rms noise of the measured tilt from reading noise and quantisation [rad]."""
        per_reading = self.noise_rms_m**2 + self.quantization_m**2 / 12.0
        return math.sqrt(2.0 * per_reading) / self.baseline_m


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, prefix='antenna_', error=StageConfigError,
                  names={'loaded_frequency_hz': 'loaded_frequency_hz'})
class AntennaConfig:
    """The antenna load: fields, units, defaults and ranges are those of the parameters
    ``antenna_load_at_s`` and ``loaded_frequency_hz`` (:mod:`pos_plant_sim.parameters`)."""

    load_at_s: float
    loaded_frequency_hz: float


@dataclass(frozen=True)
class PlantConfig:
    """Settings of the simulated stage: Ts [s] (the paper's 1e-4 s), the parts' settings,
    ``path_scales`` (how this stage differs from Eq. 27: each path's gain, frequency and
    damping factors), ``perturbation_percent`` (a further factor in [1 − p/100, 1 + p/100] on
    each of the 12, drawn from the seed on a stream of its own, so noise and vibration are
    those of the unperturbed stage) and the seed of all the plant's randomness."""

    sample_period_s: float = 1e-4
    drive: DriveConfig = field(default_factory=DriveConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    antenna: AntennaConfig = field(default_factory=AntennaConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    path_scales: PathScales = field(default_factory=PathScales)
    perturbation_percent: float = 0.0
    seed: int = 0
    model_file: str = ''
    """The stage-model file whose paths replace Eq. 27's ('' : Eq. 27)."""

    def __post_init__(self):
        if not 0 < self.sample_period_s <= 0.01:
            raise StageConfigError(
                f'sample_period_s = {self.sample_period_s!r}: must be in (0, 0.01] s')
        if not 0 <= self.perturbation_percent <= 50:
            raise StageConfigError(f'model_perturbation_percent = '
                                   f'{self.perturbation_percent!r}: must be in [0, 50] %')

    def effective_path_scales(self) -> PathScales:
        """The path factors of this stage: ``path_scales`` times the seeded draw."""
        if self.perturbation_percent == 0:
            return self.path_scales
        stream = np.random.SeedSequence(self.seed).spawn(3)[2]
        return self.path_scales.times(random_path_scales(self.perturbation_percent,
                                                         np.random.default_rng(stream)))

    @property
    def load_step(self) -> float:
        """Step at which the antenna is mounted (inf: never)."""
        if self.antenna.load_at_s < 0:
            return math.inf
        return round(self.antenna.load_at_s / self.sample_period_s)


@dataclass
class PlantOutputs:
    """What the plant shows at step k (all SI)."""

    step: int
    theta_rad: np.ndarray          # true tilt (2,), disturbance included
    omega_rad_s: np.ndarray        # stage tilt rate (2,)
    measured_rad: np.ndarray       # measured tilt (2,)
    sensor_readings_m: np.ndarray  # (4,) in SENSOR_LAYOUT order
    u_applied_v: np.ndarray        # amplifier swing / G_amp over the previous step (2,)
    stack_voltage_v: np.ndarray    # (4,) FM-1..FM-4
    disturbance_rad: np.ndarray    # base-vibration tilt included in theta (2,)
    antenna_loaded: bool
    u_effective_v: np.ndarray      # the input that drove Eq. 27 over the previous step (2,)


_BLOCK_ROWS = 4096


def _next_piece(rows: np.ndarray, row: int, stream: NoiseStream, short: int) -> np.ndarray:
    """The rows of ``rows`` from ``row`` on, then at least ``short`` more of ``stream``.
    C order always: a single row left over (C and F contiguous at once) would make numpy
    follow the new piece's order, and the kernels' compiled entry is kept for the C layout
    (the loop node's)."""
    return np.ascontiguousarray(np.concatenate([rows[row:], stream.take(short)]))


class StagePlant:
    """The simulated stage, stepped one sample at a time (:mod:`pos_plant_sim.kernels`).

    ``state`` (a :class:`~pos_plant_sim.kernels.PlantState`): all the kernels read and write
    (a compiled loop takes it after :meth:`reserve`); ``unloaded_model``, ``loaded_model``: the
    discrete Eq. 27 dynamics; ``noise_rows``: rows of sensor noise drawn at a time."""

    def __init__(self, config: PlantConfig, noise_rows: int = _BLOCK_ROWS):
        self.config = config
        ts = config.sample_period_s
        nominal = nominal_stage(config.model_file, parameter="parameter 'model_file'")
        scales = config.effective_path_scales()
        drive_periods, drive_fraction_s = split_delay(config.drive.drive_delay_s, ts)
        # Loaded from the nominal stage, then perturbed: the antenna scales this stage's
        # frequencies, so a stiffer path stays stiffer once loaded.
        self.unloaded_model = discretize(scaled_model(nominal, scales), ts, drive_fraction_s)
        self.loaded_model = discretize(scaled_model(
            loaded_model(nominal, config.antenna.loaded_frequency_hz), scales), ts,
            drive_fraction_s)
        models = (self.unloaded_model, self.loaded_model)
        sensor_seed, vibration_seed = np.random.SeedSequence(config.seed).spawn(2)
        vibration, rng = config.disturbance, np.random.default_rng(vibration_seed)
        phases = rng.uniform(0.0, 2 * math.pi, size=(2, len(vibration.tone_frequencies_hz)))
        self._noise_sources = []
        # The next pieces of noise made ahead (draw_noise_ahead, another thread): index of
        # the source -> (the row of the current piece they begin at, the rows); the pieces
        # replaced, freed there; one lock between the two threads.
        self._prepared: Dict[int, tuple] = {}
        self._retired: list = []
        self._retire = False            # draw_noise_ahead is called: it frees them
        self._noise_lock = threading.Lock()
        if config.sensor.noise_rms_m > 0:
            sensor = np.random.default_rng(sensor_seed)
            self._noise_sources.append(('sensor_noise', 'noise_row', NoiseStream(
                lambda: sensor.standard_normal((noise_rows, 4)), noise_rows)))
        if vibration.noise_rms_rad > 0:     # in the filter's blocks of 1024 steps
            blocks = noise_blocks(vibration, ts, rng)
            self._noise_sources.append(('vibration_noise', 'vibration_row', NoiseStream(
                lambda: next(blocks), 1024)))
        d, s = config.drive, config.sensor
        self.hysteresis = make_hysteresis(d.hysteresis, d.stroke_v)
        hysteresis_model, thresholds = self.hysteresis.kernel_settings()
        decay, creep_weight = creep_lags(d.creep, ts)
        lowpass, max_swing_step = amplifier_steps(d, ts)
        settings = np.zeros(1, dtype=SETTINGS)
        load_step = config.load_step
        settings[0] = (
            2**62 if load_step == math.inf else int(load_step), s.delay_steps,   # 2**62: never
            drive_periods, d.drive_delay_s > 0, drive_fraction_s > 0,
            d.creep.per_decade > 0, vibration.enabled, vibration.noise_rms_rad > 0,
            s.noise_rms_m > 0,
            s.quantization_m > 0, d.u_limit_v, d.amplifier_gain, lowpass, max_swing_step,
            d.bias_voltage_v, d.stack_voltage_max_v, creep_weight, s.baseline_m, s.standoff_m,
            s.noise_rms_m, s.quantization_m, ts)
        out = np.zeros(1, dtype=OUTPUTS)
        out[0]['stack_voltage'] = d.bias_voltage_v
        self.state = PlantState(
            x=np.zeros(8), ad=np.array([m.ad for m in models]),
            bd=np.array([m.bd for m in models]), bd_late=np.array([m.bd_late for m in models]),
            inputs=np.zeros((drive_periods + 2, 2)), c=np.array([m.c for m in models]),
            c_rate=np.array([m.c_rate for m in models]), swing=np.zeros(2),
            hysteresis=self.hysteresis.initial_state(), thresholds=thresholds,
            model=hysteresis_model, lags=np.zeros((4, len(decay))), decay=decay,
            ring=np.full((max(s.delay_steps, 1), 4), s.standoff_m),
            tone_amplitude=np.array([vibration.tone_amplitudes_x_rad,
                                     vibration.tone_amplitudes_y_rad], dtype=float),
            tone_frequency=np.array(vibration.tone_frequencies_hz, dtype=float),
            tone_phase=phases, sensor_noise=np.zeros((0, 4)),
            vibration_noise=np.zeros((0, 2)), settings=settings,
            counts=np.zeros(1, dtype=COUNTS), out=out, scratch=np.zeros(16))
        # Views of the outputs record, made once: reading a field of a record costs a
        # microsecond, and a node reads eight of them every step.
        self.shown = {name: out[name][0] for name in OUTPUTS.names if name != 'loaded'}
        """The current step's outputs by OUTPUTS' names (but 'loaded'): views, overwritten
        by each :meth:`advance` (:meth:`outputs` copies them)."""
        self._loaded, self._step = out['loaded'], self.state.counts['step']
        self.reserve(1)
        plant_observe(self.state)
        self._advance = BoundEntry(plant_advance)   # no type dispatch per step

    def reserve(self, steps: int) -> None:
        """Make sure the noise of the next ``steps`` steps is drawn: a block of N steps
        needs N rows of each noise that is on, from its current row on. Rows are drawn in
        the order of the steps, so the numbers do not depend on how a run is cut. A new
        piece makes :attr:`state` a new object of the same numba types (C-contiguous float64
        rows), so a compiled entry found for the old one takes the new one. A piece
        :meth:`draw_noise_ahead` made is taken as it is (its rows from the current one on)."""
        for index, (name, counter, stream) in enumerate(self._noise_sources):
            counts, rows = self.state.counts[0], getattr(self.state, name)
            row = int(counts[counter])
            if steps - (len(rows) - row) <= 0:
                continue
            with self._noise_lock:
                prepared = self._prepared.pop(index, None)
                if prepared is not None:          # its rows begin at row `base` of `rows`
                    base, rows = prepared
                    row -= base
                short = steps - (len(rows) - row)
                if short > 0 or prepared is None:
                    rows, row = _next_piece(rows, row, stream, max(short, 1)), 0
                if self._retire:        # freed by the other thread, not in the hand-over
                    self._retired.append(getattr(self.state, name))
                self.state = self.state._replace(**{name: rows})
                counts[counter] = row

    def draw_noise_ahead(self, steps: int) -> None:
        """Draw the noise of the next ``steps`` steps' :meth:`reserve` now, if it is not drawn
        yet (:meth:`NoiseStream.fill_ahead`; the same numbers), and, once a noise has fewer
        than 2 × ``steps`` rows left in its piece, make its next piece (the rows not read
        yet, then the next chunk): called from another thread while a loop on the wall
        clock runs a compiled block, so that its reserve between blocks neither draws nor
        copies (the copy of a 65,536-row piece's rest took 1.6-1.8 ms there). The pieces
        given up are freed here too."""
        for index, (name, counter, stream) in enumerate(self._noise_sources):
            stream.fill_ahead(-(-int(steps) // stream.rows) + 1)
            with self._noise_lock:
                self._retire = True
                self._retired.clear()
                rows = getattr(self.state, name)
                # The loop thread only moves the row on (one int64 word): read now, it is at
                # most behind, and the piece holds every row from it on.
                row = int(self.state.counts[0][counter])
                if index in self._prepared or len(rows) - row >= 2 * int(steps):
                    continue
                self._prepared[index] = (row, _next_piece(rows, row, stream, stream.rows))

    @property
    def step_index(self) -> int:
        return int(self._step[0])

    @property
    def rejected_inputs(self) -> int:
        """Commands rejected for a non-finite value (the last valid one applied instead)."""
        return int(self.state.counts[0]['rejected'])

    @property
    def hysteresis_state(self) -> np.ndarray:
        """Flattened hysteresis state of the stacks, named by ``hysteresis_layout``."""
        return self.state.hysteresis.copy()

    @property
    def hysteresis_layout(self) -> str:
        return self.hysteresis.layout

    def outputs(self) -> PlantOutputs:
        """Truth and measurement at the current step."""
        out = self.shown
        return PlantOutputs(
            step=self.step_index, theta_rad=out['theta'].copy(),
            omega_rad_s=out['omega'].copy(), measured_rad=out['measured'].copy(),
            sensor_readings_m=out['readings'].copy(), u_applied_v=out['u_applied'].copy(),
            stack_voltage_v=out['stack_voltage'].copy(),
            disturbance_rad=out['disturbance'].copy(), antenna_loaded=bool(self._loaded[0]),
            u_effective_v=out['u_effective'].copy())

    def advance(self, u_v) -> None:
        """Apply control signal ``u_v`` (2,) [V] over one period; step k → k+1.

        A command with a non-finite value is rejected (counted in ``rejected_inputs``): the
        last valid one is applied instead, 0 V before any, so no input whatsoever makes the
        stage's state non-finite (the drive chain clips every finite value).
        """
        self.reserve(1)
        self._advance(self.state, None, float(u_v[0]), float(u_v[1]), self.state)

    def simulate(self, u_sequence_v: np.ndarray, measured: bool = False) -> np.ndarray:
        """Run from the current state over ``u_sequence_v`` (N, 2); return θ (N, 2) [rad].

        θ[k] is the true tilt at step k, before u[k] is applied (the measured tilt with
        ``measured=True``).
        """
        u = np.ascontiguousarray(u_sequence_v, dtype=float).reshape(-1, 2)
        theta, measured_rad = np.empty_like(u), np.empty_like(u)
        self.reserve(len(u))
        plant_run(u, self.state, theta, measured_rad)
        return measured_rad if measured else theta


def _from_values(cls, values: Dict[str, Any], **given):
    """A ``parameter_fields`` dataclass from parameter values (lists as tuples, µrad as rad)."""
    def converted(name):
        value, listed = values[name], isinstance(values[name], (list, tuple))
        if name.endswith('_urad'):
            return tuple(v * URAD for v in value) if listed else value * URAD
        return tuple(value) if listed else value
    return cls(**{field: converted(name) for field, name in cls.PARAMETER_NAMES.items()}, **given)


def plant_config(values: Dict[str, Any], sample_period_s: float, seed: int) -> PlantConfig:
    """PlantConfig from parameter values (names of ``PARAMETERS``), Ts [s] and the seed."""
    v = values
    drive = _from_values(DriveConfig, v, hysteresis=_from_values(HysteresisConfig, v),
                         creep=_from_values(CreepConfig, v))
    try:
        scales = PathScales(tuple(v['path_gain_scale']), tuple(v['path_frequency_scale']),
                            tuple(v['path_damping_scale']))
        if v.get('model_file'):
            nominal_stage(v['model_file'], parameter="parameter 'model_file'")
    except StageModelError as error:
        raise StageConfigError(str(error)) from None
    return PlantConfig(sample_period_s=sample_period_s, drive=drive,
                       sensor=_from_values(SensorConfig, v),
                       antenna=_from_values(AntennaConfig, v),
                       disturbance=_from_values(DisturbanceConfig, v), path_scales=scales,
                       perturbation_percent=v['model_perturbation_percent'], seed=seed,
                       model_file=v.get('model_file', ''))


def plant_config_from_file(path, sample_period_s: float = 1e-4, seed: int = 0,
                           overrides: Optional[Dict[str, Any]] = None) -> PlantConfig:
    """PlantConfig from a plant params file (as the node would read it), Ts and seed."""
    return plant_config(params_file_values(path, NODE_NAME, PARAMETERS, overrides),
                        sample_period_s, seed)


def load_switch_text(step: int, loaded_frequency_hz: float) -> str:
    """The ``antenna_load_switch`` event's text (the plant node's, the loop node's)."""
    return f'antenna mounted at step {step}: tilt modes now at {loaded_frequency_hz:g} Hz'

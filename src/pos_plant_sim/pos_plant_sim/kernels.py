"""The plant's step, compiled (numba): the arithmetic of :class:`~pos_plant_sim.plant.StagePlant`.

:class:`CompiledPlant` steps the same stage as the numpy reference (``StagePlant``), with the
same operations in the same order (:mod:`pos_common.ordered`), so the two give the same
numbers bit for bit (``test/test_kernels.py``): the drive chain (saturation, amplifier
bandwidth and slew, push-pull stacks clipped to 0–V_max), the stacks' hysteresis (none,
Bouc-Wen in closed form, Prandtl-Ishlinskii) and creep, the Eq. 27 dynamics (unloaded or
loaded), base vibration and the differential sensors (noise, quantisation, delay).

It is built from a reference plant at step 0 and takes over its state and its random
streams: sensor noise and vibration noise are drawn by the reference's generators in blocks
(numpy's Generator gives the same numbers in blocks as one by one) and read by the kernels.
Kernels are compiled with ``fastmath`` off and cached on disk (``cache=True``; warmed by
``make setup``).
"""

import math

import numpy as np
from numba import njit

from pos_plant_sim.hysteresis import BoucWen, PrandtlIshlinskii
from pos_plant_sim.plant import PlantOutputs, StagePlant

__all__ = ['CompiledPlant', 'OUT', 'plant_advance', 'plant_observe', 'hysteresis_response']

# The layout of the output vector of a step (see OUT).
_THETA, _OMEGA, _MEASURED, _READINGS, _U_APPLIED, _STACK, _DISTURBANCE, _LOADED = (
    0, 2, 4, 6, 10, 12, 16, 18)
OUT = {'theta': slice(0, 2), 'omega': slice(2, 4), 'measured': slice(4, 6),
       'readings': slice(6, 10), 'u_applied': slice(10, 12), 'stack_voltage': slice(12, 16),
       'disturbance': slice(16, 18), 'antenna_loaded': slice(18, 19)}
"""Where each output of a step is in the output vector (length 19)."""
_OUT_SIZE = 19

# Integer settings and counters (one int64 array).
(_STEP, _LOAD_STEP, _HYSTERESIS, _DELAY, _RING_AT, _NOISE_ROW, _VIBRATION_ROW, _CREEP,
 _VIBRATION, _SENSOR_NOISE, _QUANTISED, _VIBRATION_NOISE, _OPERATORS, _REJECTED) = range(14)
# Float settings (one float64 array).
(_U_LIMIT, _GAIN, _LOWPASS, _MAX_SWING_STEP, _BIAS, _V_MAX, _STROKE, _ALPHA, _BETA, _GAMMA,
 _DEADBAND, _HYSTERESIS_GAIN, _PI_WEIGHT, _CREEP_WEIGHT, _BASELINE, _STANDOFF, _NOISE_RMS,
 _QUANTUM, _TS, _LAST_U_X, _LAST_U_Y) = range(21)
_NONE, _BOUC_WEN, _PRANDTL_ISHLINSKII = 0, 1, 2


@njit(cache=True, error_model='numpy', inline='always')
def _bouc_wen_state(w, change, alpha, beta, gamma):
    if change == 0.0:
        return w
    s = 1.0 if change > 0.0 else -1.0
    size = abs(change)
    if w == 0.0:
        side = s
    else:
        side = 1.0 if w > 0.0 else -1.0
    kappa = beta + gamma * s * side
    w_inf = s * alpha / kappa
    if side != s and w_inf != 0.0:
        to_zero = math.log((w - w_inf) / (0.0 - w_inf)) / kappa
        if to_zero < size:
            kappa = beta + gamma
            w_inf = s * alpha / kappa
            return w_inf + (0.0 - w_inf) * math.exp(-kappa * (size - to_zero))
    return w_inf + (w - w_inf) * math.exp(-kappa * size)


@njit(cache=True, error_model='numpy', inline='always')
def _hysteresis(v, hysteresis, thresholds, ints, p, h):
    """h(v) of the four stacks (centred voltage in, effective voltage out) [V]."""
    kind = ints[_HYSTERESIS]
    if kind == _NONE:
        for i in range(4):
            h[i] = v[i]
        return
    stroke = p[_STROKE]
    scale = p[_HYSTERESIS_GAIN] * stroke
    if kind == _BOUC_WEN:
        alpha, beta, gamma, deadband = p[_ALPHA], p[_BETA], p[_GAMMA], p[_DEADBAND]
        for i in range(4):
            nu = v[i] / stroke
            nu_w = hysteresis[4 + i]
            target = min(max(nu_w, nu - deadband), nu + deadband)
            w = _bouc_wen_state(hysteresis[i], target - nu_w, alpha, beta, gamma)
            hysteresis[i] = w
            hysteresis[4 + i] = target
            h[i] = scale * (nu - w - alpha * (nu - target))
        return
    operators = ints[_OPERATORS]
    weight = p[_PI_WEIGHT]
    for i in range(4):
        nu = v[i] / stroke
        row = 0.0
        for j in range(operators):
            at = i * operators + j
            z = min(max(hysteresis[at], nu - thresholds[j]), nu + thresholds[j])
            hysteresis[at] = z
            row = z if j == 0 else row + z
        h[i] = scale * (nu + weight * row)


@njit(cache=True, error_model='numpy')
def _hysteresis_sequence(v, state, thresholds, ints, p, out):
    """h(v[k]) of the first stack for each k, the four stacks driven alike [V]."""
    centred = np.empty(4)
    h = np.empty(4)
    for k in range(v.shape[0]):
        for i in range(4):
            centred[i] = v[k]
        _hysteresis(centred, state, thresholds, ints, p, h)
        out[k] = h[0]


def _hysteresis_settings(model, p: np.ndarray, ints: np.ndarray) -> np.ndarray:
    """A reference hysteresis model's settings written into the kernels' ``p`` and ``ints``
    (one home for both the plant and the calibration); returns its thresholds (Prandtl-
    Ishlinskii's, a placeholder otherwise)."""
    if isinstance(model, BoucWen):
        ints[_HYSTERESIS] = _BOUC_WEN
        p[_ALPHA], p[_BETA], p[_GAMMA] = model.alpha, model.beta, model.gamma
        p[_DEADBAND], p[_HYSTERESIS_GAIN], p[_STROKE] = model.deadband, model.gain, model.stroke_v
        return np.zeros(1)
    if isinstance(model, PrandtlIshlinskii):
        ints[_HYSTERESIS], ints[_OPERATORS] = _PRANDTL_ISHLINSKII, len(model.thresholds)
        p[_PI_WEIGHT], p[_HYSTERESIS_GAIN], p[_STROKE] = model.weight, model.gain, model.stroke_v
        return model.thresholds.copy()
    ints[_HYSTERESIS] = _NONE
    return np.zeros(1)


def hysteresis_response(model, v_volts: np.ndarray) -> np.ndarray:
    """The output of a fresh reference hysteresis ``model`` (BoucWen or PrandtlIshlinskii, at
    rest) over the centred voltages ``v_volts`` [V], compiled: the numbers of calling
    ``model.apply`` point by point (the plant's kernel is that arithmetic bit for bit,
    test_kernels.py), a hundred times faster — what calibrating a model costs."""
    p = np.zeros(21)
    ints = np.zeros(14, dtype=np.int64)
    thresholds = _hysteresis_settings(model, p, ints)
    state = np.zeros(8 if isinstance(model, BoucWen) else 4 * len(model.thresholds))
    out = np.empty(len(v_volts))
    _hysteresis_sequence(np.asarray(v_volts, dtype=float), state, thresholds, ints, p, out)
    return out


@njit(cache=True, error_model='numpy', inline='always')
def plant_observe(x, c, c_rate, ring, ints, p, tone_amplitude, tone_frequency, tone_phase,
                  sensor_noise, vibration_noise, out):
    """What the plant shows at its current step (true tilt, rate, readings, measurement)."""
    step = ints[_STEP]
    model = 1 if step >= ints[_LOAD_STEP] else 0
    for axis in range(2):
        disturbance = 0.0
        if ints[_VIBRATION]:
            t = step * p[_TS]
            for i in range(tone_frequency.shape[0]):
                phase = 2 * math.pi * tone_frequency[i] * t + tone_phase[axis, i]
                term = tone_amplitude[axis, i] * math.sin(phase)
                disturbance = term if i == 0 else disturbance + term
            noise = 0.0
            if ints[_VIBRATION_NOISE]:
                noise = vibration_noise[ints[_VIBRATION_ROW], axis]
            disturbance = disturbance + noise
        tilt = c[model, axis, 0] * x[0]
        rate = c_rate[model, axis, 0] * x[0]
        for j in range(1, 8):
            tilt += c[model, axis, j] * x[j]
            rate += c_rate[model, axis, j] * x[j]
        out[_THETA + axis] = tilt + disturbance
        out[_OMEGA + axis] = rate
        out[_DISTURBANCE + axis] = disturbance
    if ints[_VIBRATION] and ints[_VIBRATION_NOISE]:
        ints[_VIBRATION_ROW] += 1
    out[_LOADED] = 1.0 if model == 1 else 0.0
    half_scale = 0.5 * p[_BASELINE]
    standoff = p[_STANDOFF]
    for axis in range(2):
        half = half_scale * math.sin(out[_THETA + axis])
        out[_READINGS + 2 * axis] = standoff + half
        out[_READINGS + 2 * axis + 1] = standoff - half
    if ints[_SENSOR_NOISE]:
        row = ints[_NOISE_ROW]
        for i in range(4):
            out[_READINGS + i] = out[_READINGS + i] + p[_NOISE_RMS] * sensor_noise[row, i]
        ints[_NOISE_ROW] = row + 1
    if ints[_QUANTISED]:
        quantum = p[_QUANTUM]
        for i in range(4):
            out[_READINGS + i] = np.rint(out[_READINGS + i] / quantum) * quantum
    delay = ints[_DELAY]
    if delay:
        at = ints[_RING_AT]
        for i in range(4):
            late = ring[at, i]
            ring[at, i] = out[_READINGS + i]
            out[_READINGS + i] = late
        ints[_RING_AT] = (at + 1) % delay
    for axis in range(2):
        ratio = (out[_READINGS + 2 * axis] - out[_READINGS + 2 * axis + 1]) / p[_BASELINE]
        out[_MEASURED + axis] = math.asin(min(max(ratio, -1.0), 1.0))


@njit(cache=True, error_model='numpy', inline='always')
def plant_advance(u_x, u_y, x, ad, bd, c, c_rate, swing, stack, hysteresis, thresholds,
                  lags, decay, ring, ints, p, tone_amplitude, tone_frequency, tone_phase,
                  sensor_noise, vibration_noise, out, scratch):
    """Apply u [V] over one period (step k → k+1), then observe step k+1. A command with
    a non-finite value is rejected: the last valid one is applied (0 V before any)."""
    if math.isfinite(u_x) and math.isfinite(u_y):
        p[_LAST_U_X], p[_LAST_U_Y] = u_x, u_y
    else:
        u_x, u_y = p[_LAST_U_X], p[_LAST_U_Y]
        ints[_REJECTED] += 1
    gain = p[_GAIN]
    limit = p[_U_LIMIT]
    for axis in range(2):
        target = gain * min(max(u_x if axis == 0 else u_y, -limit), limit)
        change = p[_LOWPASS] * (target - swing[axis])
        swing[axis] = swing[axis] + min(max(change, -p[_MAX_SWING_STEP]),
                                        p[_MAX_SWING_STEP])
    bias = p[_BIAS]
    v_max = p[_V_MAX]
    centred = scratch[0:4]
    for axis in range(2):
        for side in range(2):
            swing_side = swing[axis] if side == 0 else -swing[axis]
            volts = min(max(bias + swing_side, 0.0), v_max)
            stack[2 * axis + side] = volts
            centred[2 * axis + side] = volts - bias
    h = scratch[4:8]
    _hysteresis(centred, hysteresis, thresholds, ints, p, h)
    if ints[_CREEP]:
        weight = p[_CREEP_WEIGHT]
        for i in range(4):
            last = lags.shape[1] - 1
            total = lags[i, 0]
            for j in range(1, last + 1):
                total = total + lags[i, j]
            total = total - 0.5 * lags[i, 0] - 0.5 * lags[i, last]   # trapezoid ends
            elongation = h[i] + weight * total
            for j in range(lags.shape[1]):
                lags[i, j] = h[i] + (lags[i, j] - h[i]) * decay[j]
            h[i] = elongation
    twice_gain = 2 * gain
    u_eff_x = (h[0] - h[1]) / twice_gain
    u_eff_y = (h[2] - h[3]) / twice_gain
    model = 1 if ints[_STEP] >= ints[_LOAD_STEP] else 0
    state = scratch[8:16]
    for i in range(8):
        acc = ad[model, i, 0] * x[0]
        for j in range(1, 8):
            acc += ad[model, i, j] * x[j]
        drive = bd[model, i, 0] * u_eff_x
        drive += bd[model, i, 1] * u_eff_y
        state[i] = acc + drive
    for i in range(8):
        x[i] = state[i]
    out[_U_APPLIED] = swing[0] / gain
    out[_U_APPLIED + 1] = swing[1] / gain
    for i in range(4):
        out[_STACK + i] = stack[i]
    ints[_STEP] += 1
    plant_observe(x, c, c_rate, ring, ints, p, tone_amplitude, tone_frequency, tone_phase,
                  sensor_noise, vibration_noise, out)


_BLOCK_ROWS = 4096


class CompiledPlant:
    """The stage stepped by the kernels; the same interface as ``StagePlant`` for the node.

    Parameters
    ----------
    reference : StagePlant
        A reference plant at step 0, whose models, calibration, state and random streams
        this plant takes over (the reference must not be stepped afterwards).
    noise_rows : int, optional
        Rows of sensor and vibration noise drawn at a time (a whole run's, for the ROS-free
        loop).
    """

    def __init__(self, reference: StagePlant, noise_rows: int = _BLOCK_ROWS):
        if reference.step_index != 0:
            raise ValueError('CompiledPlant takes over a reference plant at step 0')
        self.config = config = reference.config
        drive = reference.drive
        models = (reference.unloaded_model, reference.loaded_model)
        self.x = reference.state.copy()
        self.ad = np.array([m.ad for m in models])
        self.bd = np.array([m.bd for m in models])
        self.c = np.array([m.c for m in models])
        self.c_rate = np.array([m.c_rate for m in models])
        self.swing = drive.swing_v.copy()
        self.stack = drive.stack_voltage_v.copy()
        hysteresis = drive.hysteresis
        self.hysteresis_layout = hysteresis.layout
        p = np.zeros(21)
        ints = np.zeros(14, dtype=np.int64)
        self.thresholds = _hysteresis_settings(hysteresis, p, ints)
        self.hysteresis = hysteresis.state.copy()
        creep = drive.creep
        self.lags = creep.lags.copy()
        self.decay = creep.decay.copy()
        p[_CREEP_WEIGHT] = creep.weight
        d = config.drive
        p[_U_LIMIT], p[_GAIN], p[_BIAS], p[_V_MAX] = (d.u_limit_v, d.amplifier_gain,
                                                      d.bias_voltage_v, d.stack_voltage_max_v)
        p[_LOWPASS], p[_MAX_SWING_STEP] = drive._lowpass, drive._max_swing_step
        s = config.sensor
        p[_BASELINE], p[_STANDOFF], p[_NOISE_RMS], p[_QUANTUM] = (
            s.baseline_m, s.standoff_m, s.noise_rms_m, s.quantization_m)
        p[_TS] = config.sample_period_s
        self.p = p
        sensors = reference.sensors
        self.ring = np.zeros((max(s.delay_steps, 1), 4))
        for index, readings in enumerate(sensors._delayed):
            self.ring[index] = readings
        vibration = reference.vibration
        self._vibration = vibration
        self.tone_amplitude = vibration.amplitudes.copy()
        self.tone_frequency = vibration.frequencies.copy()
        self.tone_phase = vibration.phases.copy()
        load_step = config.load_step
        ints[_LOAD_STEP] = 2**62 if load_step == math.inf else int(load_step)
        ints[_DELAY], ints[_CREEP] = s.delay_steps, int(creep.enabled)
        ints[_VIBRATION] = int(vibration.enabled)
        ints[_VIBRATION_NOISE] = int(vibration._sos is not None)
        ints[_SENSOR_NOISE], ints[_QUANTISED] = int(s.noise_rms_m > 0), int(s.quantization_m > 0)
        self.ints = ints
        self._rng = sensors.rng
        self._noise_rows = int(noise_rows)
        self.sensor_noise = np.zeros((1, 4))
        self.vibration_noise = np.zeros((1, 2))
        if ints[_SENSOR_NOISE]:
            self.sensor_noise = self._rng.standard_normal((self._noise_rows, 4))
        if ints[_VIBRATION_NOISE]:
            # The reference has drawn the block that holds step 0; go on from step 1.
            blocks = [vibration._block[1:]]
            while sum(len(b) for b in blocks) < self._noise_rows:
                blocks.append(vibration.next_noise_block())
            self.vibration_noise = np.ascontiguousarray(np.concatenate(blocks))
        out = reference.outputs()
        self.scratch = np.zeros(16)
        self.out = np.zeros(_OUT_SIZE)
        for name, value in (('theta', out.theta_rad), ('omega', out.omega_rad_s),
                            ('measured', out.measured_rad), ('readings', out.sensor_readings_m),
                            ('u_applied', out.u_applied_v), ('stack_voltage', out.stack_voltage_v),
                            ('disturbance', out.disturbance_rad)):
            self.out[OUT[name]] = value
        self.out[_LOADED] = float(out.antenna_loaded)

    @property
    def step_index(self) -> int:
        return int(self.ints[_STEP])

    @property
    def antenna_loaded(self) -> bool:
        return bool(self.out[_LOADED])

    @property
    def hysteresis_state(self) -> np.ndarray:
        """Flattened hysteresis state, named by ``hysteresis_layout`` (as the reference's)."""
        return self.hysteresis.copy()

    def _refill(self) -> None:
        ints = self.ints
        if ints[_SENSOR_NOISE] and ints[_NOISE_ROW] >= len(self.sensor_noise):
            self.sensor_noise = self._rng.standard_normal((self._noise_rows, 4))
            ints[_NOISE_ROW] = 0
        if ints[_VIBRATION_NOISE] and ints[_VIBRATION_ROW] >= len(self.vibration_noise):
            self.vibration_noise = np.ascontiguousarray(self._vibration.next_noise_block())
            ints[_VIBRATION_ROW] = 0

    def kernel_arguments(self) -> tuple:
        """The arrays :func:`plant_advance` takes after u (for a compiled loop; noise for
        ``noise_rows`` steps)."""
        return (self.x, self.ad, self.bd, self.c, self.c_rate, self.swing, self.stack,
                self.hysteresis, self.thresholds, self.lags, self.decay, self.ring, self.ints,
                self.p, self.tone_amplitude, self.tone_frequency, self.tone_phase,
                self.sensor_noise, self.vibration_noise, self.out, self.scratch)

    @property
    def rejected_inputs(self) -> int:
        """Commands rejected for a non-finite value (the last valid one applied instead)."""
        return int(self.ints[_REJECTED])

    def advance(self, u_v) -> None:
        """Apply control signal ``u_v`` (2,) [V] over one period; step k → k+1."""
        self._refill()
        plant_advance(float(u_v[0]), float(u_v[1]), *self.kernel_arguments())

    def simulate(self, u_sequence_v: np.ndarray, measured: bool = False) -> np.ndarray:
        """:meth:`StagePlant.simulate <pos_plant_sim.plant.StagePlant.simulate>`, compiled:
        θ (N, 2) [rad] over ``u_sequence_v`` (N, 2) [V], θ[k] before u[k] is applied (the
        measured tilt with ``measured=True``)."""
        u_sequence_v = np.asarray(u_sequence_v, dtype=float)
        theta = np.empty_like(u_sequence_v)
        at = OUT['measured'] if measured else OUT['theta']
        for k, u in enumerate(u_sequence_v):
            theta[k] = self.out[at]
            self.advance(u)
        return theta

    def outputs(self) -> PlantOutputs:
        """Truth and measurement at the current step, as the reference gives them."""
        out = self.out
        return PlantOutputs(
            step=self.step_index, theta_rad=out[OUT['theta']].copy(),
            omega_rad_s=out[OUT['omega']].copy(), measured_rad=out[OUT['measured']].copy(),
            sensor_readings_m=out[OUT['readings']].copy(),
            u_applied_v=out[OUT['u_applied']].copy(),
            stack_voltage_v=out[OUT['stack_voltage']].copy(),
            disturbance_rad=out[OUT['disturbance']].copy(),
            antenna_loaded=bool(out[_LOADED]))

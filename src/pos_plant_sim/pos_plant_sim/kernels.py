"""The plant's step (numba): the one implementation of the simulated stage's arithmetic.

:func:`plant_advance` applies a command over one period (drive chain, hysteresis, creep,
Eq. 27 unloaded or loaded), :func:`plant_observe` shows the step (base vibration, the
differential sensors); the equations are in :mod:`~pos_plant_sim.drive`,
:mod:`~pos_plant_sim.hysteresis`, :class:`~pos_plant_sim.plant.SensorConfig`,
:mod:`~pos_plant_sim.disturbance`, and in numpy in ``test/oracles/plant.py``. All state and
settings are in one :class:`PlantState` (arrays and one-element structured arrays, read by
name), so a compiled loop runs the step without the GIL. Random numbers are drawn in Python
in blocks (:meth:`pos_plant_sim.plant.StagePlant.reserve`): a block of N steps needs N rows
of each noise. ``fastmath`` off; cached on disk (warmed by ``make setup``); uncompiled
(``.py_func``, ``NUMBA_DISABLE_JIT=1``) for debugging.
"""

import math
from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ['PlantState', 'SETTINGS', 'HYSTERESIS', 'COUNTS', 'OUTPUTS', 'RECORDED_OUTPUTS',
           'plant_advance',
           'plant_observe', 'plant_run', 'record_row', 'noise_rows_left', 'bouc_wen_state',
           'hysteresis_sequence']

NONE, BOUC_WEN, PRANDTL_ISHLINSKII = 0, 1, 2     # HYSTERESIS['kind']: HYSTERESIS_MODELS' order

HYSTERESIS = np.dtype([
    ('kind', 'i8'), ('plays', 'i8'),          # plays: Prandtl-Ishlinskii's thresholds r ≥ 1/n
    ('stroke', 'f8'), ('gain', 'f8'),         # A [V], g
    ('alpha', 'f8'), ('beta', 'f8'), ('gamma', 'f8'), ('deadband', 'f8'),   # Bouc-Wen (ε / A)
    ('weight', 'f8')], align=True)            # Prandtl-Ishlinskii's k
"""A calibrated hysteresis model's settings."""

SETTINGS = np.dtype([
    ('load_step', 'i8'), ('delay', 'i8'), ('drive_delay', 'i8'), ('drive_delayed', 'b1'),
    ('drive_late', 'b1'),
    ('creep', 'b1'), ('vibration', 'b1'), ('vibration_noise', 'b1'), ('sensor_noise', 'b1'),
    ('quantised', 'b1'),
    ('u_limit', 'f8'), ('gain', 'f8'), ('lowpass', 'f8'), ('max_swing_step', 'f8'),
    ('bias', 'f8'), ('v_max', 'f8'), ('creep_weight', 'f8'), ('baseline', 'f8'),
    ('standoff', 'f8'), ('noise_rms', 'f8'), ('quantum', 'f8'), ('ts', 'f8')], align=True)
"""The stage's settings (SI; ``load_step`` 2**62 = never; ``delay`` the sensors' whole
periods; ``drive_delay`` the drive's whole periods n, ``drive_delayed`` whether the drive is
delayed at all, ``drive_late`` whether by a fraction τ of a period too)."""

COUNTS = np.dtype([('step', 'i8'), ('ring_at', 'i8'), ('noise_row', 'i8'),
                   ('vibration_row', 'i8'), ('rejected', 'i8'), ('last_u', 'f8', (2,))],
                  align=True)
"""The step, the delay line's slot, the next noise rows, rejected commands, last valid u [V]."""

OUTPUTS = np.dtype([
    ('theta', 'f8', (2,)), ('omega', 'f8', (2,)), ('measured', 'f8', (2,)),
    ('readings', 'f8', (4,)), ('u_applied', 'f8', (2,)), ('u_effective', 'f8', (2,)),
    ('stack_voltage', 'f8', (4,)), ('disturbance', 'f8', (2,)), ('loaded', 'b1')], align=True)
"""What the plant shows at its step (see :class:`pos_plant_sim.plant.PlantOutputs`)."""
RECORDED_OUTPUTS = (('theta', 2), ('omega', 2), ('u_applied', 2), ('stack_voltage', 4),
                    ('loaded', 1), ('disturbance', 2), ('measured', 2), ('readings', 4))
"""The outputs a recording keeps per step, in the order and widths of its rows (the plant
node's sample blocks, the loop node's record); the stacks' hysteresis state follows them."""


class PlantState(NamedTuple):
    """The plant: state, settings and noise (numpy arrays; records of shape (1,))."""

    x: np.ndarray                # (8,) Eq. 27 state: each path's tilt and tilt rate
    ad: np.ndarray               # (2, 8, 8) unloaded, loaded
    bd: np.ndarray               # (2, 8, 2) input u(k − n) (Γ(Ts − τ) with a drive delay τ)
    bd_late: np.ndarray          # (2, 8, 2) input u(k − n − 1) over [0, τ) (zero if τ = 0)
    inputs: np.ndarray           # (n + 2, 2) past effective inputs u_eff [V], slot k % (n + 2)
    c: np.ndarray                # (2, 2, 8) tilt
    c_rate: np.ndarray           # (2, 2, 8) tilt rate
    swing: np.ndarray            # (2,) amplifier output swing [V]
    hysteresis: np.ndarray       # the stacks' hysteresis state (w, ν_w or the plays' z)
    thresholds: np.ndarray       # Prandtl-Ishlinskii's r_i (placeholder otherwise)
    model: np.ndarray            # (1,) HYSTERESIS
    lags: np.ndarray             # (4, n) creep lags [V]
    decay: np.ndarray            # (n,) their e^{−Ts/τ}
    ring: np.ndarray             # (max(delay, 1), 4) delay line of the readings [m]
    tone_amplitude: np.ndarray   # (2, tones) [rad]
    tone_frequency: np.ndarray   # (tones,) [Hz]
    tone_phase: np.ndarray       # (2, tones) [rad]
    sensor_noise: np.ndarray     # (rows, 4) standard normal
    vibration_noise: np.ndarray  # (rows, 2) band-limited noise [rad]
    settings: np.ndarray         # (1,) SETTINGS
    counts: np.ndarray           # (1,) COUNTS
    out: np.ndarray              # (1,) OUTPUTS
    scratch: np.ndarray          # (16,)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def bouc_wen_state(w, change, alpha, beta, gamma):
    """Bouc-Wen's w after its input moved by ``change`` (normalised), exactly: w runs
    towards w∞ = sα/κ, κ = β + γ s sgn w, as w∞ + (w0 − w∞) e^{−κ|Δν|} while sgn w holds,
    and crosses 0 at most once (then on with κ = β + γ); w0 = 0 counts as the side of s."""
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


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _hysteresis(v, state, thresholds, model, h):
    """h(v) of the four stacks (centred voltage in, out) [V]; ``model`` a (1,) HYSTERESIS."""
    m = model[0]
    if m.kind == NONE:
        for i in range(4):
            h[i] = v[i]
        return
    stroke, scale = m.stroke, m.gain * m.stroke
    if m.kind == BOUC_WEN:
        alpha, beta, gamma, deadband = m.alpha, m.beta, m.gamma, m.deadband
        for i in range(4):
            nu = v[i] / stroke
            nu_w = state[4 + i]
            target = min(max(nu_w, nu - deadband), nu + deadband)
            w = bouc_wen_state(state[i], target - nu_w, alpha, beta, gamma)
            state[i] = w
            state[4 + i] = target
            # Inside the dead band: the slope classic Bouc-Wen has just after a reversal.
            h[i] = scale * (nu - w - alpha * (nu - target))
        return
    plays, weight = m.plays, m.weight
    for i in range(4):
        nu = v[i] / stroke
        row = 0.0
        for j in range(plays):
            at = i * plays + j
            z = min(max(state[at], nu - thresholds[j]), nu + thresholds[j])
            state[at] = z
            row = z if j == 0 else row + z
        h[i] = scale * (nu + weight * row)


@njit(cache=True, nogil=True, error_model='numpy')
def hysteresis_sequence(v, state, thresholds, model, out):
    """h(v[k]) [V] of the first stack for each k, the four stacks driven alike by the
    centred voltages ``v`` [V] from ``state`` (updated); ``model`` a (1,) HYSTERESIS."""
    centred, h = np.empty(4), np.empty(4)
    for k in range(v.shape[0]):
        for i in range(4):
            centred[i] = v[k]
        _hysteresis(centred, state, thresholds, model, h)
        out[k] = h[0]


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def plant_observe(plant):
    """What the plant shows at its current step (true tilt, rate, readings, measurement);
    draws a row of each noise that is on and advances the delay line."""
    # The arrays out of the tuple once: read through it in loops they cost twice (numba 0.68).
    _observe(plant.x, plant.c, plant.c_rate, plant.ring, plant.tone_amplitude,
             plant.tone_frequency, plant.tone_phase, plant.sensor_noise, plant.vibration_noise,
             plant.settings, plant.counts, plant.out)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _observe(x, c, c_rate, ring, tone_amplitude, tone_frequency, tone_phase, sensor_noise,
             vibration_noise, settings, counts, out):
    s, n, o = settings[0], counts[0], out[0]
    step = n.step
    model = 1 if step >= s.load_step else 0
    theta, omega, shown, readings, measured = (o.theta, o.omega, o.disturbance, o.readings,
                                               o.measured)
    for axis in range(2):
        disturbance = 0.0
        if s.vibration:
            t = step * s.ts
            for i in range(tone_frequency.shape[0]):
                phase = 2 * math.pi * tone_frequency[i] * t + tone_phase[axis, i]
                term = tone_amplitude[axis, i] * math.sin(phase)
                disturbance = term if i == 0 else disturbance + term
            noise = 0.0
            if s.vibration_noise:
                noise = vibration_noise[n.vibration_row, axis]
            disturbance = disturbance + noise
        tilt = c[model, axis, 0] * x[0]
        rate = c_rate[model, axis, 0] * x[0]
        for j in range(1, 8):
            tilt += c[model, axis, j] * x[j]
            rate += c_rate[model, axis, j] * x[j]
        theta[axis] = tilt + disturbance
        omega[axis] = rate
        shown[axis] = disturbance
    if s.vibration and s.vibration_noise:
        n.vibration_row += 1
    o.loaded = model == 1
    half_scale = 0.5 * s.baseline
    for axis in range(2):
        half = half_scale * math.sin(theta[axis])
        readings[2 * axis] = s.standoff + half
        readings[2 * axis + 1] = s.standoff - half
    if s.sensor_noise:
        row = n.noise_row
        for i in range(4):
            readings[i] = readings[i] + s.noise_rms * sensor_noise[row, i]
        n.noise_row = row + 1
    if s.quantised:
        for i in range(4):
            readings[i] = np.rint(readings[i] / s.quantum) * s.quantum
    if s.delay:
        at = n.ring_at
        for i in range(4):
            late = ring[at, i]
            ring[at, i] = readings[i]
            readings[i] = late
        n.ring_at = (at + 1) % s.delay
    for axis in range(2):
        ratio = (readings[2 * axis] - readings[2 * axis + 1]) / s.baseline
        measured[axis] = math.asin(min(max(ratio, -1.0), 1.0))


# Called from Python every step (StagePlant.advance): no reference counts (``_nrt=False``;
# it allocates nothing), so its call unboxes the state's arrays without a MemInfo each.
@njit(cache=True, nogil=True, error_model='numpy', inline='always', _nrt=False)
def plant_advance(u_x, u_y, plant):
    """Apply u [V] over one period (step k → k+1), then observe step k+1. A command with
    a non-finite value is rejected: the last valid one is applied (0 V before any).

    With a drive delay of n periods and a fraction τ (``drive_delay_s``), the drive chain's
    output u_eff(k) reaches Eq. 27 n periods and τ later: over step k the input is
    u_eff(k − n − 1) on [0, τ) and u_eff(k − n) on [τ, Ts) (zero before step 0), exact for the
    held input (:func:`pos_stage_model.model.path_zoh_delayed`). The drive chain itself
    (amplifier, stacks, hysteresis, creep) is discrete in the steps, so delaying its output
    is delaying the command. ``u_applied`` and the stack voltages are the chain's, undelayed.
    """
    _advance(u_x, u_y, plant.x, plant.ad, plant.bd, plant.bd_late, plant.inputs, plant.swing,
             plant.hysteresis, plant.thresholds, plant.model, plant.lags, plant.decay,
             plant.settings, plant.counts, plant.out, plant.scratch)
    plant_observe(plant)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _advance(u_x, u_y, x, ad, bd, bd_late, inputs, swing, hysteresis, thresholds, model, lags,
             decay, settings, counts, out, scratch):
    s, n, o = settings[0], counts[0], out[0]
    last_u = n.last_u
    if math.isfinite(u_x) and math.isfinite(u_y):
        last_u[0], last_u[1] = u_x, u_y
    else:
        u_x, u_y = last_u[0], last_u[1]
        n.rejected += 1
    gain, limit = s.gain, s.u_limit
    for axis in range(2):
        target = gain * min(max(u_x if axis == 0 else u_y, -limit), limit)
        change = s.lowpass * (target - swing[axis])
        swing[axis] = swing[axis] + min(max(change, -s.max_swing_step), s.max_swing_step)
    bias, v_max = s.bias, s.v_max
    centred = scratch[0:4]
    stacks = o.stack_voltage
    for axis in range(2):
        for side in range(2):
            swing_side = swing[axis] if side == 0 else -swing[axis]
            volts = min(max(bias + swing_side, 0.0), v_max)
            stacks[2 * axis + side] = volts
            centred[2 * axis + side] = volts - bias
    h = scratch[4:8]
    _hysteresis(centred, hysteresis, thresholds, model, h)
    if s.creep:
        weight = s.creep_weight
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
    loaded = 1 if n.step >= s.load_step else 0
    in_x, in_y = u_eff_x, u_eff_y
    late_x = late_y = 0.0
    if s.drive_delayed:
        # Slot k % L holds u_eff(k), L = n + 2: u_eff(k − n) is in slot (k + 2) % L and
        # u_eff(k − n − 1) in (k + 1) % L (zeros before step 0).
        length = inputs.shape[0]
        inputs[n.step % length, 0], inputs[n.step % length, 1] = u_eff_x, u_eff_y
        now, before = (n.step + 2) % length, (n.step + 1) % length
        in_x, in_y = inputs[now, 0], inputs[now, 1]
        late_x, late_y = inputs[before, 0], inputs[before, 1]
    state = scratch[8:16]
    for i in range(8):
        acc = ad[loaded, i, 0] * x[0]
        for j in range(1, 8):
            acc += ad[loaded, i, j] * x[j]
        drive = bd[loaded, i, 0] * in_x
        drive += bd[loaded, i, 1] * in_y
        state[i] = acc + drive
    if s.drive_late:        # the part of the step still driven by the previous input
        for i in range(8):
            late = bd_late[loaded, i, 0] * late_x
            late += bd_late[loaded, i, 1] * late_y
            state[i] = state[i] + late
    for i in range(8):
        x[i] = state[i]
    o.u_applied[0] = swing[0] / gain
    o.u_applied[1] = swing[1] / gain
    o.u_effective[0], o.u_effective[1] = u_eff_x, u_eff_y
    n.step += 1


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def record_row(plant, row):
    """The current step's recorded row into ``row`` (float64, 19 + H): the outputs of
    :data:`RECORDED_OUTPUTS` in their order and widths, then the stacks' hysteresis state
    (H) — the plant node's sample-block row, the paced loop's and the remote stage's."""
    o = plant.out[0]
    row[0], row[1], row[2], row[3] = o.theta[0], o.theta[1], o.omega[0], o.omega[1]
    row[4], row[5] = o.u_applied[0], o.u_applied[1]
    for i in range(4):
        row[6 + i] = o.stack_voltage[i]
    row[10] = 1.0 if o.loaded else 0.0
    row[11], row[12] = o.disturbance[0], o.disturbance[1]
    row[13], row[14] = o.measured[0], o.measured[1]
    for i in range(4):
        row[15 + i] = o.readings[i]
    h = plant.hysteresis
    for i in range(h.shape[0]):
        row[19 + i] = h[i]


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def noise_rows_left(plant):
    """How many more advances the noise drawn so far covers (each advance reads one row of
    each noise that is on; 2**62 with none on): a compiled loop that cannot tell ahead how
    many steps it will advance returns to Python for
    :meth:`pos_plant_sim.plant.StagePlant.reserve` before it runs out."""
    s, n = plant.settings[0], plant.counts[0]
    left = 1 << 62
    if s.sensor_noise:
        left = min(left, plant.sensor_noise.shape[0] - n.noise_row)
    if s.vibration and s.vibration_noise:
        left = min(left, plant.vibration_noise.shape[0] - n.vibration_row)
    return left


@njit(cache=True, nogil=True, error_model='numpy', _nrt=False)
def plant_run(u, plant, theta, measured):
    """Apply u (N, 2) [V]; theta, measured (N, 2) [rad]: each step's before its command."""
    o = plant.out[0]
    for k in range(u.shape[0]):
        for axis in range(2):
            theta[k, axis] = o.theta[axis]
            measured[k, axis] = o.measured[axis]
        plant_advance(u[k, 0], u[k, 1], plant)

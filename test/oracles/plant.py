"""The simulated stage's step in numpy, in the notation of the docstrings it tests.

One step k → k+1 of :func:`pos_plant_sim.kernels.plant_advance` from a snapshot of a
:class:`~pos_plant_sim.kernels.PlantState` (its fields as a dict of arrays, the settings
records read by name). Written for reading, not for speed, and free to add in any order:
the tests compare it with the compiled step within 1e-9 of each signal's size.

    u      ← u if finite else the last valid u
    s      ← s + clip(λ (G clip(u, ±u_max) − s), ±Δs_max)       amplifier swing
    V      = clip(V_bias + [s_x, −s_x, s_y, −s_y], 0, V_max)      push-pull stacks
    h      = H(V − V_bias)                                        hysteresis (none, BW, PI)
    h_c    = h + w_c (Σ_i ℓ_i − ℓ_0/2 − ℓ_n/2),  ℓ ← h + (ℓ − h) e^{−Ts/τ}    creep
    u_eff  = [h_1 − h_2, h_3 − h_4] / (2 G)
    x      ← Ad x + Bd u_eff                                      Eq. 27, unloaded or loaded
             delayed by n periods and τ: Ad x + Bd u_eff(k−n) + Bd_late u_eff(k−n−1)
    θ      = C x + d,  d = Σ_i a_i sin(2π f_i k Ts + φ_i) + n_d
    r      = d0 ± (L/2) sin θ + σ n,  quantised to q, delayed
    θ_m    = asin(clip((r_a − r_b) / L, ±1))
"""

import numpy as np


def bouc_wen(w, change, alpha, beta, gamma):
    """Bouc-Wen's w after its input moved by ``change`` (arrays), the exact solution of
    dw/d|ν| = sα − (β + γ s sgn w) w on each side of w = 0."""
    s = np.where(change > 0, 1.0, -1.0)
    size = np.abs(change)
    side = np.where(w == 0, s, np.sign(w))
    kappa = beta + gamma * s * side
    w_inf = s * alpha / kappa
    moved = w_inf + (w - w_inf) * np.exp(-kappa * size)
    with np.errstate(divide='ignore', invalid='ignore'):
        to_zero = np.log((w - w_inf) / -w_inf) / kappa
    crosses = (side != s) & (w_inf != 0) & (to_zero < size)
    kappa0 = beta + gamma
    w_inf0 = s * alpha / kappa0
    crossed = w_inf0 - w_inf0 * np.exp(-kappa0 * (size - np.where(crosses, to_zero, 0.0)))
    return np.where(change == 0, w, np.where(crosses, crossed, moved))


def hysteresis(v, state, thresholds, m):
    """(h(v) of the four stacks [V], the state after it) for a HYSTERESIS record ``m``."""
    kind, stroke, scale = int(m['kind']), m['stroke'], m['gain'] * m['stroke']
    if kind == 0:
        return v.copy(), state.copy()
    nu = v / stroke
    if kind == 1:
        w, nu_w = state[:4], state[4:]
        target = np.clip(nu_w, nu - m['deadband'], nu + m['deadband'])   # play P_ε[ν]
        w = bouc_wen(w, target - nu_w, m['alpha'], m['beta'], m['gamma'])
        return scale * (nu - w - m['alpha'] * (nu - target)), np.concatenate([w, target])
    r = thresholds[:int(m['plays'])]
    z = np.clip(state.reshape(4, len(r)), nu[:, None] - r, nu[:, None] + r)
    return scale * (nu + m['weight'] * z.sum(axis=1)), z.ravel()


def drive(u, swing, s):
    """(swing, stack voltages) after u [V] for SETTINGS ``s``."""
    target = s['gain'] * np.clip(u, -s['u_limit'], s['u_limit'])
    swing = swing + np.clip(s['lowpass'] * (target - swing), -s['max_swing_step'],
                            s['max_swing_step'])
    stacks = s['bias'] + np.array([swing[0], -swing[0], swing[1], -swing[1]])
    return swing, np.clip(stacks, 0.0, s['v_max'])


def creep(h, lags, decay, weight):
    """(h with creep, the lags after the step)."""
    trapezoid = lags.sum(axis=1) - 0.5 * lags[:, 0] - 0.5 * lags[:, -1]
    return h + weight * trapezoid, h[:, None] + (lags - h[:, None]) * decay


def observe(p, step, x, ring, ring_at, noise_row, vibration_row):
    """What the sensors show at ``step`` from state x: a dict of outputs and the ring."""
    s = p['settings'][0]
    model = int(step >= s['load_step'])
    d = np.zeros(2)
    if s['vibration']:
        phase = 2 * np.pi * p['tone_frequency'] * step * s['ts'] + p['tone_phase']
        d = (p['tone_amplitude'] * np.sin(phase)).sum(axis=1)
        if s['vibration_noise']:
            d = d + p['vibration_noise'][vibration_row]
    theta = p['c'][model] @ x + d
    half = 0.5 * s['baseline'] * np.sin(theta)
    r = s['standoff'] + np.array([half[0], -half[0], half[1], -half[1]])
    if s['sensor_noise']:
        r = r + s['noise_rms'] * p['sensor_noise'][noise_row]
    if s['quantised']:
        r = np.round(r / s['quantum']) * s['quantum']
    ring = ring.copy()
    if s['delay']:
        r, ring[ring_at] = ring[ring_at].copy(), r
    measured = np.arcsin(np.clip((r[[0, 2]] - r[[1, 3]]) / s['baseline'], -1.0, 1.0))
    return {'theta': theta, 'omega': p['c_rate'][model] @ x, 'disturbance': d,
            'readings': r, 'measured': measured, 'loaded': model == 1}, ring


def step(p, u):
    """The plant's next step from the snapshot ``p`` (a dict of PlantState's arrays) under
    command u (2,) [V]: a dict of the outputs and the new state (x, swing, hysteresis, lags,
    ring)."""
    s, n = p['settings'][0], p['counts'][0]
    u = np.asarray(u, dtype=float)
    if not np.all(np.isfinite(u)):
        u = n['last_u']
    swing, stacks = drive(u, p['swing'], s)
    h, state = hysteresis(stacks - s['bias'], p['hysteresis'], p['thresholds'], p['model'][0])
    lags = p['lags']
    if s['creep']:
        h, lags = creep(h, lags, p['decay'], s['creep_weight'])
    u_eff = np.array([h[0] - h[1], h[2] - h[3]]) / (2 * s['gain'])
    model = int(n['step'] >= s['load_step'])
    inputs = p['inputs'].copy()
    if s['drive_delayed']:
        # The past inputs by step: slot k % (n + 2) holds u_eff(k).
        k, periods, length = int(n['step']), int(s['drive_delay']), len(inputs)
        inputs[k % length] = u_eff
        now, before = inputs[(k - periods) % length], inputs[(k - periods - 1) % length]
        x = (p['ad'][model] @ p['x'] + p['bd'][model] @ now
             + p['bd_late'][model] @ before)
    else:
        x = p['ad'][model] @ p['x'] + p['bd'][model] @ u_eff
    out, ring = observe(p, n['step'] + 1, x, p['ring'], n['ring_at'], n['noise_row'],
                        n['vibration_row'])
    out.update(x=x, swing=swing, hysteresis=state, lags=lags, ring=ring, inputs=inputs,
               u_effective=u_eff,
               u_applied=swing / s['gain'], stack_voltage=stacks)
    return out

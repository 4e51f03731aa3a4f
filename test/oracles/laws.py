"""The control laws' step in the paper's notation (Shao et al. 2020, Eqs. 29–37), numpy.

Plain matrices, ``@`` and ``np.linalg.solve``, in no particular order of addition: the
compiled kernels (:mod:`pos_controller.pid`, :mod:`pos_controller.rls`,
:mod:`pos_controller.mvstc`, :mod:`pos_controller.switching`,
:mod:`pos_controller.supervisor`) must give the same next step within rounding
(``test/test_law_oracles.py``). Units as the laws': Y in µrad, U in V, the laws' inputs and
the PID's in rad. The bookkeeping of the safeguards is not repeated here: whether the RLS
learns a sample (an isolated outlier, an update that would not be finite) is the kernel's
decision, passed in as ``learn``; the dead zone is one comparison and is here.

A state is read by name from the law's NamedTuple into plain arrays (:func:`read`); each
function returns the next values, leaving its arguments as they are.
"""

import numpy as np

from pos_stage_model.units import URAD


def read(state):
    """A law state as a dict of copies: arrays as they are, records as dicts by field."""
    out = {}
    for name, value in state._asdict().items():
        if value.dtype.names is None:
            out[name] = value.copy()
        elif len(value) == 1:
            out[name] = {field: value[0][field].copy() for field in value.dtype.names}
        else:
            out[name] = value.copy()
    return out


def live_parameters(state):
    """The parameters the next step uses: the pending slot if a change waits."""
    control = state['control']
    slot = 1 - control['active'] if control['pending'] else control['active']
    record = state['params'][slot]
    return {field: record[field].copy() for field in record.dtype.names}


def pid(axes, gains, ts, u_limit, r, y):
    """Both axes of the PID (module docstring of pos_controller.pid): per axis
    P = Kp e, D(k) = α D(k−1) − Kd (1 − α) (y(k) − y(k−1)) / Ts, I(k) = I(k−1) + Ki Ts e
    clamped in e's direction at the limit, u = clip(P + I + D). Returns
    (u, saturated, (P, I, D) (3, 2), P + D)."""
    e = r - y
    previous = np.where(axes['has_previous'], axes['previous'], y)
    proportional = gains['kp'] * e
    derivative = (gains['alpha'] * axes['derivative']
                  - gains['kd'] * (1 - gains['alpha']) * (y - previous) / ts)
    others = proportional + derivative
    integral = axes['integral'] + gains['ki'] * ts * e
    v = others + integral
    integral = np.where((v > u_limit) & (e > 0), np.maximum(axes['integral'], u_limit - others),
                        np.where((v < -u_limit) & (e < 0),
                                 np.minimum(axes['integral'], -u_limit - others), integral))
    u = np.clip(others + integral, -u_limit, u_limit)
    return u, np.abs(v) > u_limit, np.array([proportional, integral, derivative]), others


def rls(theta, covariance, phi, target, z, forgetting, r, drift, bound, dead_zone,
        symmetric, learn=True):
    """One sample of RLS (IV with instruments z; z = φ for least squares): ε = y − Θᵀφ,
    K = P z / (λ r + φᵀ P z), Θ += K εᵀ, P = (P − K φᵀ P) / λ + Q, made symmetric for least
    squares, rows and columns scaled so that diag P ≤ bound. Returns (Θ, P, ε)."""
    error = target - theta.T @ phi
    if not learn or np.max(np.abs(error)) <= dead_zone:
        return theta.copy(), covariance.copy(), error
    gain = covariance @ z / (forgetting * r + phi @ covariance @ z)
    theta = theta + np.outer(gain, error)
    covariance = (covariance - np.outer(gain, phi @ covariance)) / forgetting + np.diag(drift)
    if symmetric:
        covariance = 0.5 * (covariance + covariance.T)
    diagonal = np.diag(covariance)
    if np.any(diagonal > bound):
        scale = np.sqrt(np.minimum(1.0, bound / diagonal))
        covariance = covariance * np.outer(scale, scale)
    return theta, covariance, error


def regressor(y_newest_first, u_now, u_past, delay):
    """φ = [Y(k); Y(k−1); U(k); U(k−1) … U(k−d−1); 1] (the (d+1)-step predictor's)."""
    return np.concatenate([y_newest_first[0], y_newest_first[1], u_now,
                           u_past[:delay + 1].ravel(), [1.0]])


def blocks(theta, delay):
    """(G0, G1, [B0, B1, …], c) of Θ, each block as the 2×2 matrix acting on a column."""
    b = [theta[4 + 2 * j:6 + 2 * j].T for j in range(delay + 2)]
    return theta[0:2].T, theta[2:4].T, b, theta[-1]


def mvstc_step(s, settings, p, r_rad, y_rad, learn):
    """MVSTC's step k (module docstring of pos_controller.mvstc) on the state ``s`` (from
    :func:`read`; changed in place): learn from Y(k−d), then U(k) for Yr(k) = r(k+1).
    Returns (demand, minimum-variance U, F(k)) [V, V, µrad]."""
    d = settings['delay']
    Y, Yr = y_rad / URAD, r_rad / URAD
    counts = s['counts']
    counts['switched'] = False
    auxiliary = None
    if counts['steps'] >= 2 * d + 3:
        phi = regressor(s['y_history'][d:], s['u_history'][d], s['u_history'][d + 1:], d)
        target = Y + (p['fixed_weight'] @ s['u_history'][d] if settings['implicit'] else 0)
        z = phi
        if settings['instrumental']:
            z = regressor(s['yhat_history'][d:], s['u_history'][d], s['u_history'][d + 1:], d)
            auxiliary = s['theta'].T @ z
        before = s['theta'].copy()
        if settings['switching']:
            _track_standby(s, settings, phi, target)
        s['theta'], s['covariance'], s['prediction_error'] = rls(
            s['theta'], s['covariance'], phi, target, z, p['forgetting'],
            settings['noise_variance'], s['drift'], s['max_diagonal'], settings['dead_zone'],
            not settings['instrumental'], learn)
        if not settings['implicit']:       # B0 projected: invertible, well conditioned
            theta, b0 = s['theta'], s['b0_initial']
            for i in range(2):
                theta[4 + i, i] = max(theta[4 + i, i], settings['b0_min_fraction'] * abs(b0[i, i]))
            for i, j in ((0, 1), (1, 0)):
                limit = settings['max_coupling'] * theta[4 + i, i]
                theta[4 + j, i] = np.clip(theta[4 + j, i], -limit, limit)
        counts['last_change'] = (np.linalg.norm(s['theta'][:-1] - before[:-1])
                                 / max(np.linalg.norm(before[:-1]), 1e-12))
        if settings['switching']:
            _maybe_switch(s, settings)
    s['y_history'] = np.vstack([Y, s['y_history'][:-1]])
    s['observer_errors'] = np.vstack([Y - s['observer_predictions'][-1],
                                      s['observer_errors'][0]])
    if auxiliary is None or np.max(np.abs(auxiliary - Y)) > settings['instrument_reset']:
        auxiliary = Y
    s['yhat_history'] = np.vstack([auxiliary, s['yhat_history'][:-1]])
    G0, G1, B, c = blocks(s['theta'], d)
    Yk, Yk1 = s['y_history'][0], s['y_history'][1]
    # F(k): Ŷ(k+1) without B0 U(k), with the observer T = (1 − t z⁻¹)² (t = 0: C = I).
    F = G0 @ Yk + G1 @ Yk1 + sum(B[j] @ s['u_history'][j - 1] for j in range(1, d + 2)) + c
    t = settings['observer_pole'] if counts['candidate'] == 0 else \
        settings['alternate_observer_pole']
    F = F - 2 * t * s['observer_errors'][0] + t * t * s['observer_errors'][1]
    b0 = s['b0_initial'] if settings['implicit'] else B[0]
    if settings['paper']:           # Eq. 36: H U = Yr − F, H = B0 + B0⁻ᵀ ΛᵀΛ
        H = B[0] if settings['implicit'] else b0 + np.linalg.inv(b0).T * p['mu2']
        mv = np.linalg.solve(H, Yr - F)
        return mv, mv, F
    rho = (p['rho'] if counts['candidate'] == 0 or p['alternate_rho'] < 0 else
           p['alternate_rho'])
    rho = rho * (np.linalg.norm(b0) / np.linalg.norm(s['b0_initial'])) ** p['rho_exponent']
    mv = np.linalg.solve(b0, Yr - F)
    # U_ss: (I − G0 − G1) Yr = B(1) U_ss + c
    u_ss = np.linalg.solve(sum(B), (np.eye(2) - G0 - G1) @ Yr - c)
    return (mv + rho * u_ss) / (1 + rho), mv, F


def _track_standby(s, settings, phi, target):
    """Both candidates' prediction errors; the mean squares of their changes, averaged."""
    rate, counts = settings['switch_rate'], s['counts']
    errors = np.array([target - s['theta'].T @ phi, target - s['standby_theta'].T @ phi])
    s['standby_theta'][-1] += rate * errors[1]
    squares = 0.5 * np.sum((errors - s['previous_errors']) ** 2, axis=1)
    s['previous_errors'] = errors
    for name, square in zip(('switch_error_active', 'switch_error_standby'), squares,
                            strict=True):
        counts[name] = counts[name] + rate * (square - counts[name])


def _maybe_switch(s, settings):
    """The standby becomes the active model once clearly better for switch_steps steps."""
    counts = s['counts']
    active, standby = counts['switch_error_active'], counts['switch_error_standby']
    better = standby < settings['switch_ratio'] * active and active > settings['switch_min_error2']
    counts['switch_run'] = counts['switch_run'] + 1 if better else 0
    if counts['switch_run'] < settings['switch_steps']:
        return
    counts['switch_run'] = 0
    s['theta'], s['standby_theta'] = s['standby_theta'].copy(), s['theta'].copy()
    s['covariance'][:-1, :] = 0.0
    s['covariance'][:, :-1] = 0.0
    s['b0_initial'] = s['theta'][4:6].T.copy()
    counts['switch_error_active'], counts['switch_error_standby'] = standby, active
    s['previous_errors'] = s['previous_errors'][::-1].copy()
    counts['candidate'] = 1 - counts['candidate']
    counts['switched'] = True
    counts['last_change'] = 0.0


def supervised_step(state, r_rad, y_rad, learn=True):
    """One step of MVSTC under its guard with the PID as bumpless fallback
    (pos_controller.supervisor) from a law state (its NamedTuple). Returns (u, saturated,
    terms (10,), the next state as :func:`read` gives it)."""
    s = read(state)
    p, settings, counts = live_parameters(s), s['settings'], s['counts']
    demand, mv, F = mvstc_step(s, settings, p, r_rad, y_rad, learn)
    limit = settings['u_limit']
    error = np.max(np.abs(s['prediction_error']))
    counts['error_run'] = counts['error_run'] + 1 if error > settings['max_prediction_error'] else 0
    counts['saturated_run'] = counts['saturated_run'] + 1 if np.any(np.abs(demand) > limit) else 0
    tripped = (not (np.all(np.isfinite(s['theta'])) and np.all(np.isfinite(demand)))
               or counts['error_run'] >= settings['error_steps']
               or counts['last_change'] > settings['max_jump']
               or counts['saturated_run'] >= settings['saturated_steps'])
    mvstc_drives = counts['selected_mvstc'] and not counts['fallen_back']
    if tripped and settings['guard'] and mvstc_drives:
        counts['fallen_back'] = counts['hold'] = True
    healthy = not counts['fallen_back'] and not counts['error_run'] and not counts['saturated_run']
    axes = s['pid_axes']
    u_pid, saturated_pid, pid_terms, others = pid(
        {f: axes[f] for f in axes.dtype.names}, p, settings['ts'], limit, r_rad, y_rad)
    mvstc_drives = counts['selected_mvstc'] and not counts['fallen_back']
    integral = pid_terms[1]
    if counts['fallen_back'] and counts['hold']:
        u, saturated = s['safe_u'].copy(), np.zeros(2, dtype=bool)
        integral = u - others
    elif mvstc_drives and np.all(np.isfinite(demand)):
        if not counts['was_mvstc']:             # hand-back: the input does not jump
            s['handback'] = s['last_u'] - demand
        demand = demand + s['handback']
        s['handback'] = s['handback'] * settings['handback_decay']
        u, saturated = np.clip(demand, -limit, limit), np.abs(demand) > limit
        integral = u - others                  # the PID tracks: bumpless later
    else:
        u, saturated = u_pid, saturated_pid
    axes['integral'], axes['derivative'], axes['previous'] = integral, pid_terms[2], y_rad
    axes['others'], axes['has_previous'] = others, True
    s['u_history'] = np.vstack([u, s['u_history'][:-1]])
    counts['steps'] += 1
    b_slot = s['theta'][4:6].T              # B0, or H in the implicit form
    prediction = F + b_slot @ u
    s['observer_predictions'] = np.vstack([prediction, s['observer_predictions'][:-1]])
    counts['was_mvstc'] = mvstc_drives
    s['last_u'] = u.copy()
    if healthy:
        s['safe_u'], s['safe_theta'] = u.copy(), s['theta'].copy()
    terms = np.concatenate([prediction, mv, pid_terms.T.ravel()])
    return u, saturated, terms, s

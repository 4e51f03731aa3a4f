"""The dimensions' optimisation (Shao et al. 2020, Eq. 23) by particle swarm, and its check by
differential evolution.

    max  tilt range (tr, alpha_r, lf, tf)
    s.t. first natural frequency >= 450 Hz,
         0.5 <= tr <= 2 mm, 0 <= alpha_r <= 45 deg, 1 <= lf <= 3 mm, 0.5 <= tf <= 2 mm

(Eq. 23's bounds, inside Table 1's ranges.) The stage model is ``stage.analyse_stage`` on the
LS-SVR surrogates of both parts.

The PSO is the standard global-best swarm with Clerc and Kennedy's constriction coefficients
(w = 0.7298, c1 = c2 = 1.49618; "The particle swarm - explosion, stability, and convergence
in a multidimensional complex space", IEEE Trans. Evol. Comput. 6, 58-73, 2002), positions
clipped to the bounds (a particle that leaves a bound stops there, its velocity on that axis
zeroed), in the variables scaled to [0, 1]. The constraint enters as a penalty: a design
below the frequency bound scores -(its shortfall in Hz) x 1e3, below every feasible design
(whose score is the tilt in mrad, ~1). Differential evolution (scipy's, with the constraint
as a ``NonlinearConstraint``, no penalty) is the independent check.
"""

from dataclasses import dataclass
import math

import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

from .errors import DesignInputError
from .stage import DEFAULT_LAYOUT, analyse_stage, stage_batch

__all__ = ['EQ23_BOUNDS', 'FREQUENCY_BOUND_HZ', 'VARIABLES', 'pso', 'PSOResult',
           'DesignModel', 'optimise_pso', 'optimise_de', 'relative_differences',
           'on_bounds']

VARIABLES = ('tr_m', 'alpha_deg', 'lf_m', 'tf_m')
EQ23_BOUNDS = {'tr_m': (0.5e-3, 2.0e-3), 'alpha_deg': (0.0, 45.0), 'lf_m': (1.0e-3, 3.0e-3),
               'tf_m': (0.5e-3, 2.0e-3)}
FREQUENCY_BOUND_HZ = 450.0
PENALTY_PER_HZ = 1e3


@dataclass(frozen=True)
class PSOResult:
    """Best position, its value, and the iterations and evaluations spent."""

    x: np.ndarray
    value: float
    iterations: int
    evaluations: int


def pso(fun, lower, upper, n_particles=40, iterations=200, seed=0, tol=1e-10,
        patience=40):
    """Maximise ``fun`` (vectorised: (n, d) -> (n,)) over the box [lower, upper].

    Global-best PSO with constriction (module docstring). Stops after ``iterations``, or once
    the best value has not improved by more than ``tol`` (relative) for ``patience``
    iterations.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if lower.shape != upper.shape or np.any(upper <= lower):
        raise DesignInputError(f'pso bounds: lower {lower} and upper {upper}: each lower '
                               'must be below its upper')
    w, c1, c2 = 0.7298, 1.49618, 1.49618
    rng = np.random.default_rng(seed)
    d = lower.size
    span = upper - lower
    x = rng.uniform(size=(n_particles, d))
    v = rng.uniform(-1.0, 1.0, size=(n_particles, d)) * 0.1
    f = np.asarray(fun(lower + x * span), float)
    best_x, best_f = x.copy(), f.copy()
    g = int(np.argmax(best_f))
    evaluations, stale, done = n_particles, 0, 0
    for step in range(1, iterations + 1):
        done = step
        r1, r2 = rng.uniform(size=(2, n_particles, d))
        v = w * v + c1 * r1 * (best_x - x) + c2 * r2 * (best_x[g] - x)
        x = x + v
        out = (x < 0.0) | (x > 1.0)
        x = np.clip(x, 0.0, 1.0)
        v[out] = 0.0
        f = np.asarray(fun(lower + x * span), float)
        evaluations += n_particles
        better = f > best_f
        best_x[better], best_f[better] = x[better], f[better]
        previous = best_f[g]
        g = int(np.argmax(best_f))
        gain = best_f[g] - previous
        stale = stale + 1 if gain <= tol * max(1.0, abs(previous)) else 0
        if stale >= patience:
            break
    return PSOResult(lower + best_x[g] * span, float(best_f[g]), done, evaluations)


class DesignModel:
    """Tilt range and first frequency of the stage at a design, from the surrogates.

    Parameters
    ----------
    ra, fh : surrogate.PartSurrogate
    layout : stage.StageLayout
    """

    def __init__(self, ra, fh, layout=DEFAULT_LAYOUT):
        self.ra, self.fh, self.layout = ra, fh, layout

    def analyse(self, design):
        """``stage.StageResult`` at ``design`` (tr_m, alpha_deg, lf_m, tf_m)."""
        tr, alpha, lf, tf = design
        c_ra = self.ra.compliance([(tr, alpha)])[0]
        c_fh = self.fh.compliance([(lf, tf)])[0]
        return analyse_stage(c_ra, c_fh, lf, self.layout)

    def evaluate(self, designs):
        """(tilt range [rad], first frequency [Hz]) at each of ``designs`` (n, 4)."""
        designs = np.atleast_2d(designs)
        c_ra = self.ra.compliance(designs[:, :2])
        c_fh = self.fh.compliance(designs[:, 2:])
        return np.stack(stage_batch(c_ra, c_fh, designs[:, 2], self.layout), axis=1)

    def score(self, designs):
        """PSO's objective: the tilt range [mrad] if feasible, else -1e3 x the shortfall."""
        tilt, freq = self.evaluate(designs).T
        return np.where(freq >= FREQUENCY_BOUND_HZ, tilt * 1e3,
                        -PENALTY_PER_HZ * (FREQUENCY_BOUND_HZ - freq))


def _bounds(bounds):
    return (np.array([bounds[n][0] for n in VARIABLES]),
            np.array([bounds[n][1] for n in VARIABLES]))


def optimise_pso(model, bounds=EQ23_BOUNDS, seed=0, **options):
    """Eq. 23 by :func:`pso`."""
    lower, upper = _bounds(bounds)
    return pso(model.score, lower, upper, seed=seed, **options)


def optimise_de(model, bounds=EQ23_BOUNDS, seed=0):
    """Eq. 23 by ``scipy.optimize.differential_evolution``, the constraint as a
    NonlinearConstraint; variables scaled to [0, 1] as in the PSO. Returns the OptimizeResult
    (with ``designs_evaluated``, the objective's evaluations) and the optimum [SI, deg]."""
    lower, upper = _bounds(bounds)
    span = upper - lower

    def designs(u):  # DE passes (d, S) populations, and (d,) for its final check
        u = np.asarray(u, float).reshape(len(VARIABLES), -1)
        return (lower[:, None] + u * span[:, None]).T

    count = [0]

    def tilt(u):
        x = designs(u)
        count[0] += len(x)
        return -model.evaluate(x)[:, 0] * 1e3

    def frequency(u):
        return model.evaluate(designs(u))[:, 1][None, :]

    result = differential_evolution(
        tilt, [(0.0, 1.0)] * len(VARIABLES), seed=seed, tol=1e-8, atol=0, maxiter=300,
        constraints=NonlinearConstraint(frequency, FREQUENCY_BOUND_HZ, np.inf),
        vectorized=True, polish=False, updating='deferred')
    result.designs_evaluated = count[0]  # nfev counts the vectorised calls
    return result, lower + result.x * span


def relative_differences(a, b, bounds=EQ23_BOUNDS):
    """|a - b| per variable, as a fraction of b (of the variable's range where b is 0)."""
    out = {}
    for k, name in enumerate(VARIABLES):
        ref = abs(b[k]) if b[k] != 0 else bounds[name][1] - bounds[name][0]
        out[name] = abs(a[k] - b[k]) / ref
    return out


def on_bounds(x, bounds=EQ23_BOUNDS, rel=1e-3):
    """The variables within ``rel`` of their range of a bound: name -> 'lower' / 'upper'."""
    out = {}
    for k, name in enumerate(VARIABLES):
        lo, hi = bounds[name]
        if math.isclose(x[k], lo, abs_tol=rel * (hi - lo)):
            out[name] = 'lower'
        elif math.isclose(x[k], hi, abs_tol=rel * (hi - lo)):
            out[name] = 'upper'
    return out

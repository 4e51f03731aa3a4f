"""The LS-SVR surrogate of each part's compliance (Shao et al. 2020, Eqs. 9-15, 21-22).

One least-squares support-vector regressor per compliance element, as the paper writes it: the
RBF kernel K(xi, xj) = exp(-|xi - xj|^2 / sigma^2) (Eq. 14) and the bordered linear system

    [ 0   e^T        ] [b]   [0]
    [ e   Omega + I/C] [a] = [Y]                                   (Eq. 13)

with Omega_ij = K(xi, xj); the prediction is y(x) = sum_k a_k K(x_k, x) + b (Eq. 15). The
hyper-parameters (sigma, C) are chosen per element by leave-one-out cross-validation, whose
residuals LS-SVR gives in closed form: r_k = a_k / (H^-1)_kk, H the system's matrix without
its border (Cawley & Talbot 2004, "Fast exact leave-one-out cross-validation of sparse
least-squares support vector machines", Neural Networks 17, 1467-1475), so every candidate
costs one factorisation.

What is fitted (the paper does not say, and its training data span two to three decades): the
inputs are each part's two variables scaled to [0, 1] over Table 1's ranges, the lengths on a
log scale (a flexure's compliance goes as a power of its thickness and length, so log C is
nearly linear in log t; on a linear scale the thin end's curvature costs several per cent
between the grid's levels), the angle linearly; a diagonal
compliance C_ii is fitted as log C_ii (positive everywhere, its relative accuracy uniform over
the range), a coupling C_ij as atanh(rho_ij), rho_ij = C_ij / sqrt(C_ii C_jj) in (-1, 1): the
RA's z and stack rows are nearly collinear where its legs are thin and flat (rho ~ -0.86 at
tr = 0.5 mm, alpha = 9 deg), and the stage's axial stiffness with the stack in place goes as
1 - rho^2; atanh spreads that end of the range (fitting rho itself left k_z 13 % off a direct
FEA there). The element is rebuilt from them. Entries zero by symmetry (below 1e-9 of their
row's and column's scale in every training row) stay zero.
"""

from dataclasses import dataclass
import functools
import math

import numpy as np
import scipy.linalg as sla

from .data import load
from .errors import DesignDataError, DesignInputError
from .geometry import TABLE1_RANGES
from .parts import PARTS

__all__ = ['rbf_kernel', 'LSSVR', 'loo_residuals', 'select_hyperparameters', 'SIGMA_GRID',
           'C_GRID', 'PartSurrogate', 'shipped_surrogate', 'full_scale_error', 'nonzero_elements']

# Candidate hyper-parameters: the kernel width in the scaled inputs (the 5 x 5 grid's spacing
# is 0.25) and the regularisation.
SIGMA_GRID = tuple(float(s) for s in np.geomspace(0.15, 4.0, 15))
C_GRID = tuple(float(c) for c in np.geomspace(1e0, 1e10, 21))
ZERO_BY_SYMMETRY = 1e-9


def rbf_kernel(xa, xb, sigma):
    """Eq. 14: exp(-|xa_i - xb_j|^2 / sigma^2) for rows of ``xa`` (n, d) and ``xb`` (m, d)."""
    xa, xb = np.atleast_2d(xa), np.atleast_2d(xb)
    d2 = ((xa[:, None, :] - xb[None, :, :]) ** 2).sum(axis=2)
    return np.exp(-d2 / sigma ** 2)


def _solve(omega, y, c):
    """Eq. 13 by the Schur complement of the border: H = Omega + I/C (symmetric positive
    definite), b = e^T H^-1 y / e^T H^-1 e, a = H^-1 (y - b e). Returns b, a and H^-1."""
    h = omega + np.eye(len(y)) / c
    factor = sla.cho_factor(h)
    h_inv = sla.cho_solve(factor, np.eye(len(y)))
    e = np.ones(len(y))
    b = float(e @ h_inv @ y / (e @ h_inv @ e))
    a = h_inv @ (y - b * e)
    return b, a, h_inv


def loo_residuals(x, y, sigma, c):
    """Exact leave-one-out residuals y_k - y_(-k)(x_k) of the LS-SVR with bias.

    With the bias, the bordered system's inverse gives them: r_k = a_k / (A^-1)_kk, A the
    whole (N + 1) x (N + 1) matrix of Eq. 13 (its first row and column the border); the test
    checks this against N refits.
    """
    omega = rbf_kernel(x, x, sigma)
    n = len(y)
    a_mat = np.zeros((n + 1, n + 1))
    a_mat[0, 1:] = a_mat[1:, 0] = 1.0
    a_mat[1:, 1:] = omega + np.eye(n) / c
    sol = np.linalg.solve(a_mat, np.concatenate([[0.0], y]))
    a_inv_diag = np.diag(np.linalg.inv(a_mat))[1:]
    return sol[1:] / a_inv_diag


@dataclass
class LSSVR:
    """Least-squares SVR with bias and RBF kernel (Eqs. 9-15).

    Parameters
    ----------
    sigma : float > 0
        Kernel width (Eq. 14), in the units of the inputs.
    c : float > 0
        Regularisation C (Eq. 13's I/C).
    """

    sigma: float
    c: float
    x_: np.ndarray = None
    alpha_: np.ndarray = None
    bias_: float = None

    def __post_init__(self):
        if not (self.sigma > 0 and math.isfinite(self.sigma)):
            raise DesignInputError(f'LSSVR sigma = {self.sigma!r} must be > 0')
        if not (self.c > 0 and math.isfinite(self.c)):
            raise DesignInputError(f'LSSVR c = {self.c!r} must be > 0')

    def fit(self, x, y):
        """Solve Eq. 13 for the training inputs ``x`` (n, d) and targets ``y`` (n,)."""
        x, y = np.atleast_2d(np.asarray(x, float)), np.asarray(y, float)
        if len(x) != len(y) or len(y) < 2:
            raise DesignInputError(f'LSSVR.fit: {len(x)} inputs and {len(y)} targets; '
                                   'need the same number, at least 2')
        self.bias_, self.alpha_, _ = _solve(rbf_kernel(x, x, self.sigma), y, self.c)
        self.x_ = x
        return self

    def predict(self, x):
        """Eq. 15 at the rows of ``x`` (n, d)."""
        return rbf_kernel(x, self.x_, self.sigma) @ self.alpha_ + self.bias_


def select_hyperparameters(x, y, sigmas=SIGMA_GRID, cs=C_GRID):
    """(sigma, C, LOO RMS) minimising the leave-one-out RMS residual over the grid."""
    best = None
    for sigma in sigmas:
        for c in cs:
            try:
                r = loo_residuals(x, y, sigma, c)
            except np.linalg.LinAlgError:
                continue
            rms = float(np.sqrt(np.mean(r ** 2)))
            if np.isfinite(rms) and (best is None or rms < best[2]):
                best = (sigma, c, rms)
    if best is None:
        raise DesignDataError('no hyper-parameters on the grid give a solvable LS-SVR')
    return best


def full_scale_error(predicted, reference):
    """The paper's full-scale error [%]: max |predicted - reference| over the points, divided
    by the reference's span (max - min) over them."""
    predicted, reference = np.asarray(predicted, float), np.asarray(reference, float)
    span = float(np.max(reference) - np.min(reference))
    if span <= 0:
        raise DesignDataError('full-scale error: the reference values do not vary')
    return 100.0 * float(np.max(np.abs(predicted - reference))) / span


def nonzero_elements(matrices):
    """Upper-triangle (i, j) not zero by symmetry in the stacked ``matrices`` (n, m, m)."""
    m = np.asarray(matrices)
    d = np.sqrt(np.abs(np.einsum('kii->ki', m)))
    scaled = np.abs(m) / (d[:, :, None] * d[:, None, :])
    keep = scaled.max(axis=0) > ZERO_BY_SYMMETRY
    return [(i, j) for i in range(m.shape[1]) for j in range(i, m.shape[1]) if keep[i, j]]


def _scale(part, points):
    """The inputs in [0, 1] over Table 1's ranges: lengths [m] on a log scale, angles linear."""
    names = PARTS[part]['variables']
    u = np.atleast_2d(np.asarray(points, float)).copy()
    out = np.empty_like(u)
    for k, name in enumerate(names):
        lo, hi = TABLE1_RANGES[name]
        if name.endswith('_m'):
            out[:, k] = np.log(u[:, k] / lo) / math.log(hi / lo)
        else:
            out[:, k] = (u[:, k] - lo) / (hi - lo)
    return out


class PartSurrogate:
    """The LS-SVR surrogate of one part's whole compliance matrix.

    Parameters
    ----------
    part : 'RA' or 'FH'
    content : mapping, optional
        The part's data (``pos_design.data.load(part)``; read if not given).
    """

    def __init__(self, part, content=None):
        if part not in PARTS:
            raise DesignInputError(f'part = {part!r}; allowed: {", ".join(PARTS)}')
        content = content or load(part)
        self.part = part
        self.dofs = tuple(content['dofs'])
        self.x_train = np.array([r['point'] for r in content['training']], float)
        self.c_train = np.array([r['compliance'] for r in content['training']], float)
        self.x_valid = np.array([r['point'] for r in content['validation']], float)
        self.c_valid = np.array([r['compliance'] for r in content['validation']], float)
        self.elements = nonzero_elements(self.c_train)
        u = _scale(part, self.x_train)
        self.models, self.hyper = {}, {}
        for i, j in self.elements:
            y = self._target(self.c_train, i, j)
            sigma, c, rms = select_hyperparameters(u, y)
            self.models[i, j] = LSSVR(sigma, c).fit(u, y)
            self.hyper[i, j] = {'sigma': sigma, 'C': c, 'loo_rms': rms}

    @staticmethod
    def _target(c, i, j):
        if i == j:
            return np.log(c[:, i, i])
        return np.arctanh(c[:, i, j] / np.sqrt(c[:, i, i] * c[:, j, j]))

    def targets(self, i, j, which='training'):
        """The fitted quantity of element (i, j) at the training or validation points."""
        return self._target(self.c_train if which == 'training' else self.c_valid, i, j)

    def compliance(self, points):
        """The compliance matrices (n, m, m) [SI] at ``points`` (n, 2) (SI and degrees)."""
        points = np.atleast_2d(np.asarray(points, float))
        u = _scale(self.part, points)
        m = len(self.dofs)
        out = np.zeros((len(points), m, m))
        for (i, j), model in self.models.items():
            if i == j:
                out[:, i, i] = np.exp(model.predict(u))
        for (i, j), model in self.models.items():
            if i != j:
                out[:, i, j] = out[:, j, i] = np.tanh(model.predict(u)) * np.sqrt(
                    out[:, i, i] * out[:, j, j])
        return out

    def validation_errors(self):
        """Full-scale error [%] of every fitted element on the validation points."""
        pred = self.compliance(self.x_valid)
        return {(i, j): full_scale_error(pred[:, i, j], self.c_valid[:, i, j])
                for i, j in self.elements}

    def element_name(self, i, j):
        return f'C[{self.dofs[i]},{self.dofs[j]}]'


@functools.lru_cache(maxsize=None)
def shipped_surrogate(part):
    """The surrogate of ``part`` on the shipped data, fitted once per process."""
    return PartSurrogate(part)

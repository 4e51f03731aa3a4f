"""The stage on four flexible mechanisms: stiffness, mass, natural frequencies, tilt range
(Shao et al. 2020, Eqs. 1-8 and 20), SI units throughout.

**The FM** (Eq. 20): the FH stands on the RA's loading face, so a load (F, M) at the FH's top
reaches the RA's top as (F, M + r x F), r = (0, 0, l_FH), and the RA's top motion (U, Theta)
moves the FH's top by U - r x Theta. With A that load transfer,

    C_FM = C_FH + A^T C_RA A,

exactly (both parts' loading faces are rigid in their models, the interface shared). Eq. 20
as printed keeps only the first power of l_FH in the translations (c_FM,xx = c_FH,xx + c_RA,xx
+ c_RA,x-thy l_FH); the exact form has 2 l_FH c_RA,x-thy + l_FH^2 c_RA,thy-thy there. The
RA's stack port (the seats' separation, ``parts``) carries through as a seventh row.

**The stack** (Eq. 6): a spring kp with a free stroke d33 V, P = kp (d33 V - delta), P its
push on the seats and delta their separation. Eliminating the port, the FM holds the stage
with K_eff = K_tt - K_ts K_st / (K_ss + kp) (K = C_FM^-1, 7 x 7; t the top, s the port) and
pushes it, at q = 0, with the wrench -g d33 V, g = K_ts kp / (K_ss + kp). Without the stack
(the port free) K_FM = (C_FM 6 x 6)^-1.

**The stage** (Eqs. 1-4): FM-1 and FM-2 at (0, +-l) with their stacks along x (they tilt the
stage about x), FM-3 and FM-4 at (+-l, 0) with their stacks along y (about y); the FMs' frame
is ``geometry``'s (z up, x along the stack). The rigid stage's motion q = (U, Theta) at O, the
centre of the plane of the FM tops, moves FM i's top by B_i q; the stage's stiffness is
K = sum B_i^T K_FM,i B_i, its mass matrix the rigid bodies' (plate, antenna) about O with
their centres of mass above it, and the frequencies solve K phi = omega^2 M phi (Eqs. 3-4,
with M and K full rather than diagonal). Eq. 2's diagonal K is what this gives when the FMs'
couplings are dropped: k_z = 4 k_FM,z, k_thz = 4 k_FM,x l^2 + 4 k_FM,thz (the test checks it).

**The tilt** (Eqs. 5-8): the stage's static response to FM-1's and FM-2's strokes +-d33 dV
(push-pull about the bias: one stack at 120 V, the other at 0 V, both at 60 V at rest),
K q = -sum B_i^T g_i d33 dV_i; Eq. 8 is its reduction to the FMs' (port, z) stiffness. Each
mode's share of that static tilt (its term of the modal expansion) says which modes the tilt
response shows: the *tilt mode* is the lowest carrying 10 % or more. With the antenna on, the
tilt splits between a rocking mode (tilt with sway, about an axis below the stage) and a
rotation about the antenna's centre of mass; Eq. 27's one resonance per path cannot hold
both.
"""

from dataclasses import dataclass, field
import math

import numpy as np
import scipy.linalg as sla

from .errors import DesignInputError
from .geometry import PAPER_FIXED, STAGE_ASSUMED
from .fea import STEEL

__all__ = ['STACK', 'StackActuator', 'StageLayout', 'load_transfer', 'fm_compliance',
           'fm_stiffness_with_stack', 'skew', 'rigid_transfer', 'fm_frames',
           'stage_stiffness', 'rigid_body_mass', 'DEFAULT_LAYOUT', 'stage_batch', 'stage_mass',
           'Mode', 'natural_modes', 'push_pull_load', 'TILT_SHARE_SIGNIFICANT',
           'tilt_range', 'StageResult', 'analyse_stage', 'DOF_LABELS']

DOF_LABELS = ('x', 'y', 'z', 'θx', 'θy', 'θz')


@dataclass(frozen=True)
class StackActuator:
    """A multilayer PZT stack: stiffness and free stroke.

    Parameters
    ----------
    stiffness_n_per_m : float > 0
    stroke_m : float > 0
        Free stroke at ``max_voltage_v``.
    max_voltage_v : float > 0
    source : str
    """

    stiffness_n_per_m: float
    stroke_m: float
    max_voltage_v: float
    source: str = ''

    def __post_init__(self):
        for name in ('stiffness_n_per_m', 'stroke_m', 'max_voltage_v'):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise DesignInputError(f'StackActuator.{name} = {value!r} must be > 0')

    @property
    def d33_m_per_v(self):
        """Free stroke per volt [m/V] (Eq. 6's equivalent d33)."""
        return self.stroke_m / self.max_voltage_v


# The paper's stack: 10 x 10 x 18 mm, 18 um at 120 V. A PICMA stack of exactly that size and
# stroke is Physik Instrumente's P-888.51 (PICMA Stack Multilayer Piezo Actuators, P-882 -
# P-888 datasheet: 10 x 10 x 18 mm, 18 um at 0-120 V, blocking force 3600 N, stiffness
# 200 N/um; blocking force = stiffness x stroke, 200 N/um x 18 um = 3600 N).
STACK = StackActuator(stiffness_n_per_m=200e6, stroke_m=18e-6, max_voltage_v=120.0,
                      source='Physik Instrumente P-888.51 (PICMA stack, 10 x 10 x 18 mm): '
                             '18 um at 120 V, 3600 N blocking force, 200 N/um')


@dataclass(frozen=True)
class StageLayout:
    """The stage's assumed dimensions (``geometry.STAGE_ASSUMED``), one field each [SI]."""

    fm_arm_m: float = STAGE_ASSUMED['fm_arm_m']
    plate_side_m: float = STAGE_ASSUMED['plate_side_m']
    plate_thickness_m: float = STAGE_ASSUMED['plate_thickness_m']
    antenna_mass_kg: float = STAGE_ASSUMED['antenna_mass_kg']
    antenna_radius_m: float = STAGE_ASSUMED['antenna_radius_m']
    antenna_height_m: float = STAGE_ASSUMED['antenna_height_m']
    density_kg_m3: float = STEEL.rho_kg_m3
    stack: StackActuator = field(default=STACK)


DEFAULT_LAYOUT = StageLayout()


def skew(r):
    """[r]x, the matrix of r x ."""
    x, y, z = r
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def load_transfer(r):
    """A (6 x 6): the wrench (F, M) at a point r above a body's reference point, as a wrench
    there: (F, M + r x F). Its transpose moves the reference point's (U, Theta) to r."""
    a = np.eye(6)
    a[3:, :3] = skew(r)
    return a


def fm_compliance(c_ra, c_fh, fh_length_m):
    """The FM's compliance (7 x 7, SI) at the FH's top: C_FH + A^T C_RA A on the top's six
    DOFs, the RA's stack port as the seventh (``c_ra`` 7 x 7, ``c_fh`` 6 x 6)."""
    c_ra, c_fh = np.asarray(c_ra, float), np.asarray(c_fh, float)
    if c_ra.shape != (7, 7) or c_fh.shape != (6, 6):
        raise DesignInputError(f'fm_compliance: RA {c_ra.shape}, FH {c_fh.shape}; '
                               'expected (7, 7) and (6, 6)')
    a = load_transfer((0.0, 0.0, fh_length_m))
    c = np.zeros((7, 7))
    c[:6, :6] = c_fh + a.T @ c_ra[:6, :6] @ a
    c[:6, 6] = a.T @ c_ra[:6, 6]
    c[6, :6] = c[:6, 6]
    c[6, 6] = c_ra[6, 6]
    return c


def fm_stiffness_with_stack(c_fm, kp):
    """(K_eff 6 x 6, g 6): the FM's stiffness at its top with the stack (stiffness ``kp``
    [N/m]) in its cavity, and its push per metre of free stroke (the wrench -g per m acts on
    the stage at q = 0). ``kp`` = 0: the port free, K_eff = (C 6 x 6)^-1, g = 0."""
    k = np.linalg.inv(np.asarray(c_fm, float))
    k_tt, k_ts, k_ss = k[:6, :6], k[:6, 6], k[6, 6]
    k_eff = k_tt - np.outer(k_ts, k_ts) / (k_ss + kp)
    return 0.5 * (k_eff + k_eff.T), k_ts * kp / (k_ss + kp)


def rigid_transfer(p, rotation):
    """B (6 x 6): the stage's motion (U, Theta) at O to the motion at p in a frame whose axes
    are the columns of ``rotation`` (global components)."""
    r6 = np.zeros((6, 6))
    r6[:3, :3] = r6[3:, 3:] = np.asarray(rotation, float).T
    b = np.eye(6)
    b[:3, 3:] = -skew(p)
    return r6 @ b


def fm_frames(arm_m):
    """The four FMs: (position, rotation local -> global), FM-1 to FM-4."""
    along_x = np.eye(3)
    along_y = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return [((0.0, arm_m, 0.0), along_x), ((0.0, -arm_m, 0.0), along_x),
            ((arm_m, 0.0, 0.0), along_y), ((-arm_m, 0.0, 0.0), along_y)]


def stage_stiffness(k_fm, arm_m):
    """K (6 x 6) of the rigid stage at O on four FMs of stiffness ``k_fm`` (6 x 6, each in
    its own frame at its top)."""
    k = np.zeros((6, 6))
    for p, rot in fm_frames(arm_m):
        b = rigid_transfer(p, rot)
        k += b.T @ k_fm @ b
    return 0.5 * (k + k.T)


def rigid_body_mass(mass_kg, centre_m, inertia_c):
    """M (6 x 6) about O of a rigid body: mass, centre of mass (3,) from O, inertia about
    its centre (3 x 3) [kg m^2]."""
    s = skew(centre_m)
    m = np.zeros((6, 6))
    m[:3, :3] = mass_kg * np.eye(3)
    m[:3, 3:] = -mass_kg * s
    m[3:, :3] = mass_kg * s
    m[3:, 3:] = np.asarray(inertia_c, float) - mass_kg * s @ s
    return m


def stage_mass(layout, antenna=False):
    """The plate (and with ``antenna`` the antenna) as M about O.

    The plate: a steel square a x a x h on the FM tops (centre h/2 above O); the antenna: a
    uniform thin disc of radius R, centre of mass H above O (the plane of the FM tops, about
    which its tilt inertia m (R^2/4 + H^2) is the one ``docs/design.md`` quotes)."""
    a, h = layout.plate_side_m, layout.plate_thickness_m
    m = layout.density_kg_m3 * a * a * h
    mass = rigid_body_mass(m, (0.0, 0.0, h / 2),
                           np.diag([m * (a * a + h * h) / 12] * 2 + [m * a * a / 6]))
    if antenna:
        ma, r = layout.antenna_mass_kg, layout.antenna_radius_m
        mass += rigid_body_mass(ma, (0.0, 0.0, layout.antenna_height_m),
                                np.diag([ma * r * r / 4] * 2 + [ma * r * r / 2]))
    return mass


@dataclass(frozen=True)
class Mode:
    """A natural mode: frequency [Hz], its name (the DOF with the largest share of the
    mode's kinetic energy) and that share, its shape (mass-normalised), and its share of the
    static tilt about x under the push-pull drive (0 if no drive was given)."""

    frequency_hz: float
    name: str
    share: float
    shape: np.ndarray
    tilt_share: float = 0.0


TILT_SHARE_SIGNIFICANT = 0.1
"""A mode carrying at least this share of the static push-pull tilt is a tilt mode."""


def natural_modes(k, m, drive=None):
    """The modes of K phi = omega^2 M phi, lowest first (Eqs. 3-4).

    With ``drive`` (the load vector of the push-pull stroke, (6,)), each mode's share of the
    static tilt about x: the modal expansion K^-1 = sum phi phi^T / omega^2 splits the static
    theta_x = e_3^T K^-1 drive into one term per mode, phi_3 (phi^T drive) / omega^2.
    """
    lam, phi = sla.eigh(k, m)
    terms = np.zeros(len(lam))
    if drive is not None:
        terms = phi[3, :] * (phi.T @ drive) / lam
        terms = terms / terms.sum()
    modes = []
    for i in range(len(lam)):
        v = phi[:, i]
        energy = v * (m @ v)
        j = int(np.argmax(energy))
        modes.append(Mode(float(np.sqrt(max(lam[i], 0.0)) / (2 * math.pi)), DOF_LABELS[j],
                          float(energy[j] / energy.sum()), v, float(terms[i])))
    return modes


def push_pull_load(g, layout, delta_v=None):
    """The load (6,) on the stage at O when FM-1's stack gets +dV and FM-2's -dV about the
    bias (``delta_v`` default half the stack's range: one at 120 V, the other at 0 V)."""
    delta_v = layout.stack.max_voltage_v / 2 if delta_v is None else delta_v
    stroke = layout.stack.d33_m_per_v * delta_v
    load = np.zeros(6)
    for (p, rot), sign in zip(fm_frames(layout.fm_arm_m)[:2], (1.0, -1.0), strict=True):
        load -= rigid_transfer(p, rot).T @ g * sign * stroke
    return load


def tilt_range(k_stage, g, layout, delta_v=None):
    """The stage's motion q (6,) under :func:`push_pull_load`; its element 3 is the tilt
    about x [rad]."""
    return np.linalg.solve(k_stage, push_pull_load(g, layout, delta_v))


@dataclass(frozen=True)
class StageResult:
    """What the stage model gives at one design."""

    c_fm: np.ndarray
    k_fm: np.ndarray
    k_stage: np.ndarray
    modes: list
    modes_loaded: list
    tilt_rad: float
    gain_rad_per_stack_volt: float

    def mode(self, name, loaded=False):
        """The (first) mode named ``name`` (x, y, z, θx, θy, θz)."""
        for mode in (self.modes_loaded if loaded else self.modes):
            if mode.name == name:
                return mode
        raise DesignInputError(f'no mode named {name!r}')

    def tilt_mode(self, loaded=False):
        """The lowest mode carrying at least TILT_SHARE_SIGNIFICANT of the static push-pull
        tilt (the first resonance the tilt response shows)."""
        modes = self.modes_loaded if loaded else self.modes
        return next(m for m in modes if m.tilt_share >= TILT_SHARE_SIGNIFICANT)

    def dominant_tilt_mode(self, loaded=False):
        """The mode carrying the largest share of the static push-pull tilt."""
        return max(self.modes_loaded if loaded else self.modes, key=lambda m: m.tilt_share)

    @property
    def first_frequency_hz(self):
        return self.modes[0].frequency_hz


def analyse_stage(c_ra, c_fh, lf_m, layout=DEFAULT_LAYOUT, with_stack=True):
    """The stage model at one design from its parts' compliances (``c_ra`` 7 x 7, ``c_fh``
    6 x 6, SI) and the FH's leaf length ``lf_m`` (for l_FH); ``with_stack``: the stacks in
    the cavities (their stiffness in the FMs'); the tilt always includes them."""
    l_fh = 2 * PAPER_FIXED['l1_m'] + PAPER_FIXED['l2_m'] + 2 * lf_m
    c_fm = fm_compliance(c_ra, c_fh, l_fh)
    k_eff, g = fm_stiffness_with_stack(c_fm, layout.stack.stiffness_n_per_m)
    k_fm = k_eff if with_stack else np.linalg.inv(c_fm[:6, :6])
    k_stage = stage_stiffness(k_fm, layout.fm_arm_m)
    drive = push_pull_load(g, layout)
    modes = natural_modes(k_stage, stage_mass(layout), drive)
    loaded = natural_modes(k_stage, stage_mass(layout, antenna=True), drive)
    q = tilt_range(stage_stiffness(k_eff, layout.fm_arm_m), g, layout)
    delta_v = layout.stack.max_voltage_v / 2
    return StageResult(c_fm, k_fm, k_stage, modes, loaded, float(abs(q[3])),
                       float(abs(q[3]) / delta_v))



def stage_batch(c_ra, c_fh, lf_m, layout=DEFAULT_LAYOUT):
    """Tilt range [rad] and first natural frequency [Hz] (unloaded, stacks in place) of many
    designs at once: ``c_ra`` (n, 7, 7), ``c_fh`` (n, 6, 6), ``lf_m`` (n,). The same model
    as :func:`analyse_stage` (the tests check it), in batched numpy for the optimisers."""
    c_ra, c_fh = np.asarray(c_ra, float), np.asarray(c_fh, float)
    lf_m = np.asarray(lf_m, float)
    n = len(lf_m)
    l_fh = 2 * PAPER_FIXED['l1_m'] + PAPER_FIXED['l2_m'] + 2 * lf_m
    a = np.tile(np.eye(6), (n, 1, 1))
    a[:, 3, 1] = -l_fh
    a[:, 4, 0] = l_fh
    c = np.zeros((n, 7, 7))
    at = np.transpose(a, (0, 2, 1))
    c[:, :6, :6] = c_fh + at @ c_ra[:, :6, :6] @ a
    c[:, :6, 6] = (at @ c_ra[:, :6, 6:7])[:, :, 0]
    c[:, 6, :6] = c[:, :6, 6]
    c[:, 6, 6] = c_ra[:, 6, 6]
    k = np.linalg.inv(c)
    kp = layout.stack.stiffness_n_per_m
    k_ts, k_ss = k[:, :6, 6], k[:, 6, 6]
    k_eff = k[:, :6, :6] - k_ts[:, :, None] * k_ts[:, None, :] / (k_ss + kp)[:, None, None]
    g = k_ts * (kp / (k_ss + kp))[:, None]
    frames = fm_frames(layout.fm_arm_m)
    bs = np.array([rigid_transfer(p, rot) for p, rot in frames])
    k_stage = np.einsum('fji,njk,fkl->nil', bs, k_eff, bs)
    k_stage = 0.5 * (k_stage + np.transpose(k_stage, (0, 2, 1)))
    chol = np.linalg.cholesky(stage_mass(layout))
    li = np.linalg.inv(chol)
    lam = np.linalg.eigvalsh(li @ k_stage @ li.T)
    first = np.sqrt(np.maximum(lam[:, 0], 0.0)) / (2 * math.pi)
    stroke = layout.stack.d33_m_per_v * layout.stack.max_voltage_v / 2
    load = -stroke * (np.einsum('ji,nj->ni', bs[0], g) - np.einsum('ji,nj->ni', bs[1], g))
    q = np.linalg.solve(k_stage, load[:, :, None])[:, :, 0]
    return np.abs(q[:, 3]), first

"""The two parts' compliances: one call per part and design point, and the points of Table 1.

The compliance is 6 x 6 for the FH and 7 x 7 for the RA: rows and columns (x, y, z, theta_x,
theta_y, theta_z) of the loading face's reference point in the FM frame (``geometry``), and for
the RA a seventh, the stack port: the load is a unit push on each stack seat (1 N, apart), its
displacement the seats' separation increase. The RA's 6 x 6 block is its compliance with the
seats free; the port row gives the input compliance and the input-to-output transmission the
tilt model of the next step needs (Eqs. 5-8).
"""

import numpy as np

from .fea import STEEL, part_compliance, seat_push_load
from .geometry import SHIPPED_DENSITIES, TABLE1_LEVELS, TABLE1_RANGES, FlexureHinge, \
    RhombicAmplifier

__all__ = ['PARTS', 'DOF_NAMES', 'ra_compliance', 'fh_compliance', 'grid_points',
           'validation_points', 'VALIDATION_SEED', 'compliance_of']

PARTS = {
    'RA': {'variables': ('tr_m', 'alpha_deg'), 'dofs': 7},
    'FH': {'variables': ('lf_m', 'tf_m'), 'dofs': 6},
}
DOF_NAMES = ('x', 'y', 'z', 'theta_x', 'theta_y', 'theta_z', 'stack')
VALIDATION_SEED = 31


def ra_compliance(tr_m, alpha_deg, density=None, material=STEEL, quarter=True):
    """RA compliance (7 x 7, SI) at leg thickness ``tr_m`` [m] and angle ``alpha_deg`` [deg].

    ``density``: a MeshDensity (default the RA's shipped one). ``quarter``: solve the quarter
    model by symmetry (the same numbers as the whole mesh, to round-off; the tests check it)."""
    ra = RhombicAmplifier(tr_m, alpha_deg)
    density = density or SHIPPED_DENSITIES['RA']
    mesh = ra.mesh(density, quarter=quarter)
    push = (lambda m: seat_push_load(m, ra.seat_facets(m), ra.seat_area_m2), 'SS')
    return part_compliance(mesh, ra.clamped_facets(mesh), ra.loading_facets(mesh),
                           ra.reference_point(), material, extra_loads=[push], quarter=quarter)


def fh_compliance(lf_m, tf_m, density=None, material=STEEL, quarter=True):
    """FH compliance (6 x 6, SI) at leaf length ``lf_m`` [m] and thickness ``tf_m`` [m]
    (``density``: a MeshDensity, default the FH's shipped one)."""
    fh = FlexureHinge(lf_m, tf_m)
    density = density or SHIPPED_DENSITIES['FH']
    mesh = fh.mesh(density, quarter=quarter)
    return part_compliance(mesh, fh.clamped_facets(mesh), fh.loading_facets(mesh),
                           fh.reference_point(), material, quarter=quarter,
                           interfaces=fh.interfaces(density, quarter=quarter))


def compliance_of(part, point, density=None, material=STEEL):
    """Compliance of ``part`` ('RA' or 'FH') at ``point`` (its two variables, SI and deg;
    ``density`` default the part's shipped one)."""
    if part == 'RA':
        return ra_compliance(*point, density=density, material=material)
    if part == 'FH':
        return fh_compliance(*point, density=density, material=material)
    raise ValueError(f'part = {part!r}; allowed: RA, FH')


def grid_points(part):
    """Table 1's 5 x 5 points of ``part``, first variable slowest."""
    a, b = PARTS[part]['variables']
    return [(va, vb) for va in TABLE1_LEVELS[a] for vb in TABLE1_LEVELS[b]]


def validation_points(part, n=9, seed=VALIDATION_SEED):
    """``n`` interior points of Table 1's ranges: a Latin hypercube (one point in each n-th of
    each range, none on a range's end), drawn with numpy's default generator from ``seed``."""
    rng = np.random.default_rng([seed, 0 if part == 'RA' else 1])
    names = PARTS[part]['variables']
    cols = []
    for name in names:
        lo, hi = TABLE1_RANGES[name]
        strata = (rng.permutation(n) + rng.uniform(0.05, 0.95, n)) / n
        cols.append(lo + strata * (hi - lo))
    return [tuple(float(c[k]) for c in cols) for k in range(n)]

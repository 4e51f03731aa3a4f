"""Regenerate the FEA training and validation data and the mesh-convergence table.

    python -m pos_design.design_data [--data-dir DIR]   # regenerate DIR in place, compare
    python -m pos_design.design_data --check OUT_DIR    # regenerate into OUT_DIR, fail if any
                                                        # entry moved by >= 0.1 % from DIR

DIR defaults to the package's data folder (the source tree's, or the installed share).

Per part (RA, FH): Table 1's 5 x 5 points and 9 seeded interior points, at the shipped mesh
density; then the convergence study (three densities at a few points). A progress line per
point. Entries are compared on their row's and column's scale
(:func:`pos_design.data.max_normalised_difference`).
"""

import argparse
import concurrent.futures
import datetime
import os
import platform
import sys
import time

import numpy as np
import scipy

from . import data
from .fea import INTORDER, SOLVER, STEEL
from .geometry import ASSUMED, GEOMETRY_VERSION, PAPER_FIXED, SHIPPED_DENSITY, TABLE2, \
    MeshDensity
from .parts import DOF_NAMES, PARTS, VALIDATION_SEED, compliance_of, grid_points, \
    validation_points
from . import fea

__all__ = ['CONVERGENCE_DENSITIES', 'CONVERGENCE_POINTS', 'TOLERANCE', 'provenance',
           'generate_part', 'generate_convergence', 'main']

TOLERANCE = 1e-3  # regenerated data must agree with the shipped within 0.1 %

# Coarser, shipped, finer (size and elements across a thin feature both scale).
CONVERGENCE_DENSITIES = (MeshDensity(1.5e-3, 1), SHIPPED_DENSITY, MeshDensity(0.7e-3, 3))
# Table 2's point of each part, and the FH's shortest, thinnest leaves (the corners' share of its
# compliance is the largest there).
CONVERGENCE_POINTS = {
    'RA': ((TABLE2['tr_m'], TABLE2['alpha_deg']),),
    'FH': ((TABLE2['lf_m'], TABLE2['tf_m']), (0.5e-3, 0.5e-3)),
}


def _round(x):
    return float(f'{x:.7e}')


def provenance(density, wall_s=None):
    """The facts a data file needs to be reproduced."""
    return {
        'generator': 'python -m pos_design.design_data (make design-data)',
        'geometry_version': GEOMETRY_VERSION,
        'paper_fixed': dict(PAPER_FIXED),
        'assumed': dict(ASSUMED),
        'mesh': {'rule': 'pos_design.geometry.MeshDensity', 'size_m': density.size_m,
                 'n_thin': density.n_thin, 'model': 'quarter (symmetry planes x = 0, y = 0)',
                 'cells': 'hexahedra, grid lines on every face of the solid'},
        'element': {'name': f'ElementVector({fea.SCALAR_ELEMENT.__name__})', 'order': 2,
                    'quadrature': f'Gauss, intorder = {INTORDER} (3 x 3 x 3 points)'},
        'solver': SOLVER,
        'loading': 'rigid loading face by master-slave elimination (u = U + Theta x r), '
                   'unit forces and moments at its centre; opposite face clamped',
        'material': {'E_pa': STEEL.E_pa, 'nu': STEEL.nu, 'rho_kg_m3': STEEL.rho_kg_m3,
                     'source': STEEL.source},
        'units': 'SI: m/N, rad/(N m), cross terms m/(N m) = rad/N',
        'libraries': {'python': platform.python_version(), 'scikit-fem': _version('skfem'),
                      'numpy': np.__version__, 'scipy': scipy.__version__},
        'machine': {'platform': platform.platform(), 'cpus': os.cpu_count()},
        'generated_utc': datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec='seconds'),
        'wall_s': None if wall_s is None else round(wall_s, 1),
    }


def _version(module):
    from importlib.metadata import version
    return version('scikit-fem') if module == 'skfem' else version(module)


def _row(part, point, density):
    c = compliance_of(part, point, density=density)
    return {'point': [float(v) for v in point],
            'compliance': [[_round(v) for v in row] for row in c.matrix],
            'n_dofs': int(c.n_dofs), 'n_elements': int(c.n_elements),
            'volume_m3': _round(c.volume_m3), 'solve_s': round(c.solve_s, 2)}


def generate_part(part, density=SHIPPED_DENSITY, log=print, jobs=1):
    """The data file's content for ``part``: training (5 x 5) and validation (9) rows,
    computed by ``jobs`` worker processes (each point is independent)."""
    t0 = time.perf_counter()
    sets = {'training': grid_points(part), 'validation': validation_points(part)}
    tasks = [(name, point) for name, points in sets.items() for point in points]
    rows = {name: [] for name in sets}
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(_row, part, point, density) for _, point in tasks]
        for k, ((name, point), future) in enumerate(zip(tasks, futures, strict=True)):
            rows[name].append(future.result())
            log(f'{part} {name} {k + 1}/{len(tasks)} point={point[0]:.6g},{point[1]:.6g} '
                f'{rows[name][-1]["solve_s"]:.1f} s', flush=True)
    content = {'provenance': provenance(density, time.perf_counter() - t0),
               'part': part, 'variables': list(PARTS[part]['variables']),
               'dofs': list(DOF_NAMES[:PARTS[part]['dofs']]),
               'validation_seed': VALIDATION_SEED}
    content.update(rows)
    return content


def generate_convergence(log=print):
    """The convergence study: each point's compliance at the three densities, and the largest
    change of an entry that is not zero by symmetry between successive densities."""
    t0 = time.perf_counter()
    studies = []
    for part, points in CONVERGENCE_POINTS.items():
        for point in points:
            levels = []
            for density in CONVERGENCE_DENSITIES:
                row = _row(part, point, density)
                row.update({'size_m': density.size_m, 'n_thin': density.n_thin})
                levels.append(row)
                log(f'convergence {part} point={point[0]:.6g},{point[1]:.6g} '
                    f'size={density.size_m * 1e3:g} mm n_thin={density.n_thin} '
                    f'{row["solve_s"]:.1f} s diagonal={np.diag(row["compliance"]).tolist()}',
                    flush=True)
            studies.append({'part': part, 'point': [float(v) for v in point],
                            'levels': levels, 'changes': _changes(levels)})
    return {'provenance': provenance(SHIPPED_DENSITY, time.perf_counter() - t0),
            'densities': [{'size_m': d.size_m, 'n_thin': d.n_thin}
                          for d in CONVERGENCE_DENSITIES],
            'studies': studies}


def _significant(c):
    """Entries of ``c`` that are not zero by symmetry (on their row's and column's scale)."""
    d = np.sqrt(np.abs(np.diag(c)))
    return np.abs(c) / np.outer(d, d) > 1e-6


def _changes(levels):
    """Per entry (named) the relative change between successive levels, in %."""
    mats = [np.asarray(lv['compliance']) for lv in levels]
    mask = _significant(mats[-1])
    out = {}
    for i, j in zip(*np.nonzero(np.triu(mask)), strict=True):
        name = f'C[{DOF_NAMES[i]},{DOF_NAMES[j]}]'
        out[name] = [round(float(100 * (b[i, j] - a[i, j]) / b[i, j]), 3)
                     for a, b in zip(mats[:-1], mats[1:], strict=True)]
    return out


def _point_text(part, point):
    """'tr = 1.16 mm, alpha_r = 10.36 deg' style text of a point."""
    parts = []
    for name, value in zip(PARTS[part]['variables'], point, strict=True):
        if name.endswith('_deg'):
            parts.append(f'{name[:-4]} = {value:.4g} deg')
        else:
            parts.append(f'{name[:-2]} = {value * 1e3:.4g} mm')
    return ', '.join(parts)


def convergence_table(content):
    """The convergence study as a markdown table: per part, point and entry not zero by
    symmetry, the change between successive densities (%)."""
    dens = content['densities']
    steps = [f'{a["size_m"] * 1e3:g}/{a["n_thin"]} -> {b["size_m"] * 1e3:g}/{b["n_thin"]}'
             for a, b in zip(dens[:-1], dens[1:], strict=True)]
    lines = ['| part | point | entry | ' + ' | '.join(f'change {s} (%)' for s in steps) + ' |',
             '|---|---|---|' + '---|' * len(steps)]
    for s in content['studies']:
        point = _point_text(s['part'], s['point'])
        for name, ch in s['changes'].items():
            lines.append(f'| {s["part"]} | {point} | {name} | '
                         + ' | '.join(f'{v:+.2f}' for v in ch) + ' |')
    return '\n'.join(lines)


def _compare(name, fresh, shipped):
    worst = 0.0
    keys = ('training', 'validation') if name != 'convergence' else ()
    for key in keys:
        for a, b in zip(fresh[key], shipped[key], strict=True):
            if a['point'] != b['point']:
                raise data.DesignDataError(f'{name} {key}: point {a["point"]} != {b["point"]}')
            worst = max(worst, data.max_normalised_difference(a['compliance'], b['compliance']))
    if name == 'convergence':
        for s, t in zip(fresh['studies'], shipped['studies'], strict=True):
            for a, b in zip(s['levels'], t['levels'], strict=True):
                worst = max(worst, data.max_normalised_difference(a['compliance'],
                                                                  b['compliance']))
    return worst


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--check', metavar='OUT_DIR',
                        help='write into OUT_DIR and fail if any entry moved by >= 0.1 %%')
    parser.add_argument('--data-dir', default=None,
                        help='the shipped data folder (default: the package\'s)')
    parser.add_argument('--only', choices=('RA', 'FH', 'convergence'), action='append',
                        help='regenerate only these (repeatable)')
    parser.add_argument('--jobs', type=int, default=2,
                        help='worker processes per part (default 2, the machine\'s cores)')
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f'--jobs = {args.jobs}; allowed: an integer >= 1')
    names = args.only or ['RA', 'FH', 'convergence']
    t0 = time.perf_counter()
    failed = False
    for name in names:
        content = (generate_convergence() if name == 'convergence'
                   else generate_part(name, jobs=args.jobs))
        try:
            shipped = data.load(name, folder=args.data_dir)
        except data.DesignDataError:
            shipped = None
        path = data.save(name, content, folder=args.check or args.data_dir)
        if shipped is None:
            print(f'{name}: wrote {path} (nothing shipped to compare with)')
        else:
            worst = _compare(name, content, shipped)
            ok = worst < TOLERANCE
            failed |= not ok
            print(f'{name}: wrote {path}; largest change from the shipped data '
                  f'{100 * worst:.4f} % ({"within" if ok else "NOT within"} 0.1 %)')
        if name == 'convergence':
            print(convergence_table(content))
    print(f'design data: {time.perf_counter() - t0:.0f} s in all')
    return 1 if (failed and args.check) else 0


if __name__ == '__main__':
    sys.exit(main())

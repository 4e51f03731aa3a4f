"""Regenerate the FEA training and validation data and the mesh-convergence table.

    python -m pos_design.design_data [--data-dir DIR]   # regenerate DIR in place, compare
    python -m pos_design.design_data --check OUT_DIR    # regenerate into OUT_DIR, fail if any
                                                        # entry moved by >= 0.1 % from DIR
    ... --part FH                                       # one part only: its data file and its
                                                        # convergence studies (the other part's
                                                        # studies are kept as shipped)

DIR defaults to the package's data folder (the source tree's, or the installed share).

Per part (RA, FH): Table 1's 5 x 5 points and 9 seeded interior points, at the part's shipped
mesh density; then the convergence study (three densities at a few points). A progress line per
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
from .geometry import ASSUMED, GEOMETRY_VERSION, MESH_LAYOUT, PAPER_FIXED, SHIPPED_DENSITIES, \
    TABLE2, MeshDensity
from .parts import DOF_NAMES, PARTS, VALIDATION_SEED, compliance_of, grid_points, \
    validation_points
from . import fea

__all__ = ['CONVERGENCE_DENSITIES', 'CONVERGENCE_POINTS', 'TOLERANCE', 'compare_with_shipped',
           'mesh_record', 'same_mesh', 'provenance',
           'generate_part', 'generate_convergence', 'main']

TOLERANCE = 1e-3  # regenerated data must agree with the shipped within 0.1 %

# Per part: coarser, shipped, finer (the element size, the elements across a thin feature and,
# where the part is graded, the corner layers all refine together).
CONVERGENCE_DENSITIES = {
    'RA': (MeshDensity(1.5e-3, 1), SHIPPED_DENSITIES['RA'], MeshDensity(0.7e-3, 3)),
    'FH': (MeshDensity(1.5e-3, 1, corner_layers=1), SHIPPED_DENSITIES['FH'],
           MeshDensity(0.7e-3, 3, corner_layers=3)),
}
# Table 2's point of each part; for the FH also three corners of Table 1: the shortest, thinnest
# leaves (the root corners' share of the compliance is the largest there), the longest thin ones
# and the shortest thick ones.
CONVERGENCE_POINTS = {
    'RA': ((TABLE2['tr_m'], TABLE2['alpha_deg']),),
    'FH': ((TABLE2['lf_m'], TABLE2['tf_m']), (0.5e-3, 0.5e-3), (3.0e-3, 0.5e-3),
           (0.5e-3, 3.0e-3)),
}


def _round(x):
    return float(f'{x:.7e}')


def mesh_record(density, part):
    """A MeshDensity of ``part`` ('RA' or 'FH') as the data files record it, with the part's
    mesh layout (``geometry.MESH_LAYOUT``)."""
    return {'size_m': density.size_m, 'n_thin': density.n_thin,
            'corner_layers': density.corner_layers, 'corner_ratio': density.corner_ratio,
            'layout': MESH_LAYOUT[part]}


def same_mesh(a, b):
    """Whether two recorded meshes (a provenance's ``mesh``) are the same: a record without
    corner layers (older files have neither field) means none, and without layers their ratio
    does not matter; one without a layout is layout 1."""
    def key(m):
        layers = m.get('corner_layers', 0)
        return (m['size_m'], m['n_thin'], layers, m.get('corner_ratio') if layers else None,
                m.get('layout', 1))
    return key(a) == key(b)


def provenance(density, wall_s=None, part=None):
    """The facts a data file needs to be reproduced (``density``: ``part``'s MeshDensity, or
    for the convergence file a mapping of part to its densities)."""
    if isinstance(density, MeshDensity):
        mesh = mesh_record(density, part)
    else:
        mesh = {'densities': {p: [mesh_record(d, p) for d in ds]
                              for p, ds in density.items()}}
    return {
        'generator': 'python -m pos_design.design_data (make design-data)',
        'geometry_version': GEOMETRY_VERSION,
        'paper_fixed': dict(PAPER_FIXED),
        'assumed': dict(ASSUMED),
        'mesh': {'rule': 'pos_design.geometry.MeshDensity', **mesh,
                 'model': 'quarter (symmetry planes x = 0, y = 0)',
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


def generate_part(part, density=None, log=print, jobs=1):
    """The data file's content for ``part``: training (5 x 5) and validation (9) rows at
    ``density`` (default the part's shipped one), computed by ``jobs`` worker processes (each
    point is independent)."""
    density = density or SHIPPED_DENSITIES[part]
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
    content = {'provenance': provenance(density, time.perf_counter() - t0, part),
               'part': part, 'variables': list(PARTS[part]['variables']),
               'dofs': list(DOF_NAMES[:PARTS[part]['dofs']]),
               'validation_seed': VALIDATION_SEED}
    content.update(rows)
    return content


def _study(part, point, log=print):
    """One convergence study: ``point``'s compliance at ``part``'s three densities."""
    t0 = time.perf_counter()
    levels = []
    for density in CONVERGENCE_DENSITIES[part]:
        row = _row(part, point, density)
        row.update(mesh_record(density, part))
        levels.append(row)
        log(f'convergence {part} point={point[0]:.6g},{point[1]:.6g} '
            f'size={density.size_m * 1e3:g} mm n_thin={density.n_thin} '
            f'corner_layers={density.corner_layers} '
            f'{row["solve_s"]:.1f} s diagonal={np.diag(row["compliance"]).tolist()}',
            flush=True)
    return {'part': part, 'point': [float(v) for v in point],
            'generated_utc': provenance(SHIPPED_DENSITIES[part], part=part)['generated_utc'],
            'wall_s': round(time.perf_counter() - t0, 1),
            'levels': levels, 'changes': _changes(levels)}


def generate_convergence(parts=tuple(CONVERGENCE_POINTS), shipped=None, log=print, jobs=1):
    """The convergence study: each point's compliance at its part's three densities, and the
    change of every entry not zero by symmetry between successive densities; ``jobs`` worker
    processes take one point each.

    Only the studies of ``parts`` are computed; the other parts' are taken unchanged from
    ``shipped`` (the shipped convergence content), each with the time it was generated.
    """
    t0 = time.perf_counter()
    kept = {}
    for s in (shipped or {}).get('studies', []):
        if s['part'] not in parts:
            s = dict(s)
            s.setdefault('generated_utc', shipped['provenance']['generated_utc'])
            kept.setdefault(s['part'], []).append(s)
    for part in CONVERGENCE_POINTS:
        if part not in parts and part not in kept:
            raise data.DesignDataError(
                f'convergence: no shipped study of {part} to keep; regenerate it too')
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {part: [pool.submit(_study, part, point) for point in points]
                   for part, points in CONVERGENCE_POINTS.items() if part in parts}
        studies = []
        for part in CONVERGENCE_POINTS:
            studies += ([f.result() for f in futures[part]] if part in futures
                        else kept[part])
    return {'provenance': provenance(CONVERGENCE_DENSITIES, time.perf_counter() - t0),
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


def _density_text(level):
    """'1/2/1' style text of a level's density: size [mm] / n_thin / corner layers."""
    return (f'{level["size_m"] * 1e3:g}/{level["n_thin"]}/{level.get("corner_layers", 0)}')


def convergence_table(content):
    """The convergence study as a markdown table: per part, point and entry not zero by
    symmetry, the change between successive densities (%), the densities written
    size [mm] / n_thin / corner layers."""
    lines = ['| part | point | densities | entry | change coarser -> shipped (%) '
             '| change shipped -> finer (%) |',
             '|---|---|---|---|---|---|']
    for s in content['studies']:
        point = _point_text(s['part'], s['point'])
        dens = ', '.join(_density_text(lv) for lv in s['levels'])
        for name, ch in s['changes'].items():
            lines.append(f'| {s["part"]} | {point} | {dens} | {name} | '
                         + ' | '.join(f'{v:+.2f}' for v in ch) + ' |')
    return '\n'.join(lines)


def compare_with_shipped(name, fresh, shipped):
    """Largest normalised change of ``fresh`` from ``shipped``, over what both hold at the same
    mesh, and a list of what could not be compared (a different mesh, a new study)."""
    worst, apart = 0.0, []
    if name != 'convergence':
        if not same_mesh(fresh['provenance']['mesh'], shipped['provenance']['mesh']):
            return None, [f'the mesh differs from the shipped file\'s '
                          f'({shipped["provenance"]["mesh"]})']
        for key in ('training', 'validation'):
            for a, b in zip(fresh[key], shipped[key], strict=True):
                if a['point'] != b['point']:
                    raise data.DesignDataError(
                        f'{name} {key}: point {a["point"]} != {b["point"]}')
                worst = max(worst, data.max_normalised_difference(a['compliance'],
                                                                  b['compliance']))
        return worst, apart
    old = {(t['part'], tuple(t['point'])): t for t in shipped['studies']}
    for s in fresh['studies']:
        key = (s['part'], tuple(s['point']))
        t = old.get(key)
        if t is None or len(s['levels']) != len(t['levels']) or not all(
                same_mesh(a, b) for a, b in zip(s['levels'], t['levels'], strict=True)):
            apart.append(f'{s["part"]} {_point_text(*key)}: '
                         + ('new' if t is None else 'other densities'))
            continue
        for a, b in zip(s['levels'], t['levels'], strict=True):
            worst = max(worst, data.max_normalised_difference(a['compliance'],
                                                              b['compliance']))
    return worst, apart


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--check', metavar='OUT_DIR',
                        help='write into OUT_DIR and fail if any entry moved by >= 0.1 %%')
    parser.add_argument('--data-dir', default=None,
                        help='the shipped data folder (default: the package\'s)')
    parser.add_argument('--only', choices=('RA', 'FH', 'convergence'), action='append',
                        help='regenerate only these (repeatable)')
    parser.add_argument('--part', choices=tuple(CONVERGENCE_POINTS), action='append',
                        help='only this part (repeatable): its data file and its convergence '
                             'studies; the other part\'s studies are kept as shipped')
    parser.add_argument('--jobs', type=int, default=2,
                        help='worker processes per part, and for the convergence study '
                             '(default 2, the machine\'s cores)')
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f'--jobs = {args.jobs}; allowed: an integer >= 1')
    parts = tuple(args.part or CONVERGENCE_POINTS)
    names = [n for n in (args.only or ['RA', 'FH', 'convergence'])
             if n == 'convergence' or n in parts]
    t0 = time.perf_counter()
    failed = False
    for name in names:
        try:
            shipped = data.load(name, folder=args.data_dir)
        except data.DesignDataError:
            shipped = None
        content = (generate_convergence(parts, shipped, jobs=args.jobs)
                   if name == 'convergence'
                   else generate_part(name, jobs=args.jobs))
        path = data.save(name, content, folder=args.check or args.data_dir)
        worst, apart = ((None, []) if shipped is None
                        else compare_with_shipped(name, content, shipped))
        if shipped is None:
            print(f'{name}: wrote {path} (nothing shipped to compare with)')
        elif worst is not None:
            ok = worst < TOLERANCE
            failed |= not ok
            print(f'{name}: wrote {path}; largest change from the shipped data '
                  f'{100 * worst:.4f} % ({"within" if ok else "NOT within"} 0.1 %)')
        for note in apart:  # stale shipped data: a --check fails on them
            print(f'{name}: not compared: {note}')
        failed |= bool(apart)
        if name == 'convergence':
            print(convergence_table(content))
    print(f'design data: {time.perf_counter() - t0:.0f} s in all')
    return 1 if (failed and args.check) else 0


if __name__ == '__main__':
    sys.exit(main())

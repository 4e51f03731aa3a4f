"""The structural design from the shipped data: surrogate, stage model, optimisation,
sensitivity, and the stage's tilt dynamics as a model file (``make design``).

    python -m pos_design.design [--docs docs/design.md] [--figures docs/figures]
                                [--models config/design] [--no-fea-optimum] [--no-write]

Prints ``name=value`` lines (the Table 2 figures, the surrogate's largest full-scale error,
the PSO / DE agreement, ...), writes its tables between the markers of ``docs/design.md``
(``design_report``), its figures as PNG, and the model files of Table 2's design and of the
optimum (unloaded and loaded) in the stage-model file's format.
"""

import argparse
import concurrent.futures
import dataclasses
import math
import sys
import time

import numpy as np

from . import data
from .codesign import codesign_designs
from .design_data import mesh_record, same_mesh
from .errors import DesignDataError, DesignInputError
from .geometry import SHIPPED_DENSITIES, TABLE2
from .optimise import EQ23_BOUNDS, FREQUENCY_BOUND_HZ, VARIABLES, DesignModel, on_bounds, \
    optimise_de, optimise_pso, relative_differences
from .parts import compliance_of
from .stage import DEFAULT_LAYOUT, STACK, analyse_stage
from .surrogate import PartSurrogate, full_scale_error
from pos_common.doc_markers import check_marked_page
from pos_stage_model.model_file import ModelPath, StageModelFile

__all__ = ['PAPER', 'sklearn_check', 'shipped_fea', 'direct_fea', 'fea_comparison',
           'sensitivity', 'SENSITIVITY_FIELDS', 'PART_ASSUMED', 'part_sensitivity',
           'tilt_model_file', 'tilt_model_paths',
           'DAMPING_RATIO', 'AMPLIFIER_GAIN', 'CROSS_COUPLING', 'main']

# The paper's figures (Table 2's design; Section 3.4 and Eq. 27).
PAPER = {'tilt_range_mrad': 1.3, 'first_frequency_hz': 496.0, 'tilt_frequency_hz': 710.0,
         'loaded_tilt_frequency_hz': 87.0, 'fea_first_frequency_hz': 472.0,
         'loaded_theta_z_frequency_hz': 35.0}
# The drive of the stage model file (paper-digest: V = 60 V +- 10 u): tilt per volt of u.
AMPLIFIER_GAIN = 10.0
# Assumed damping ratio of the tilt mode (Eq. 27's identified ~0.008; the structure does not
# give it): stated, and varied by the studies that use the file.
DAMPING_RATIO = 0.008
# The cross paths: the symmetric model has none; the file's format needs a non-zero gain, so
# they carry Eq. 27's coupling ratios (xy/xx, yx/yy), a fabrication asymmetry the model cannot
# produce.
CROSS_COUPLING = {'xy': 6.838e7 / 4.788e9, 'yx': 5.681e7 / 4.585e9}
TOLERANCE_FEA = 0.05


def sklearn_check(surrogate):
    """Largest difference [% of each element's full scale] between the LS-SVR and
    scikit-learn's KernelRidge on the validation points, at the LS-SVR's hyper-parameters.

    KernelRidge (RBF, gamma = 1 / sigma^2, alpha = 1 / C) has no bias; the bias of Eq. 13 is
    the b for which KernelRidge's dual coefficients on y - b sum to zero (Eq. 12's third
    condition), linear in b, so two KernelRidge fits give it. Everything else is sklearn's.
    """
    from sklearn.kernel_ridge import KernelRidge
    from .surrogate import _scale
    u = _scale(surrogate.part, surrogate.x_train)
    uv = _scale(surrogate.part, surrogate.x_valid)
    worst = 0.0
    for (i, j), model in surrogate.models.items():
        y = surrogate.targets(i, j)

        def krr(shift, model=model, y=y):
            return KernelRidge(alpha=1.0 / model.c, kernel='rbf',
                               gamma=1.0 / model.sigma ** 2).fit(u, y - shift)
        s0, s1 = krr(0.0).dual_coef_.sum(), krr(1.0).dual_coef_.sum()
        b = s0 / (s0 - s1)
        ref = krr(b).predict(uv) + b
        ours = model.predict(uv)
        span = np.ptp(surrogate.targets(i, j, 'validation'))
        worst = max(worst, 100.0 * float(np.max(np.abs(ours - ref))) / span)
    return worst


def shipped_fea(part, point):
    """The shipped FEA compliance of ``part`` at ``point`` at its shipped density, from the
    convergence studies (None if no study holds it)."""
    content = data.load('convergence')
    for study in content['studies']:
        if study['part'] != part or not np.allclose(study['point'], point, rtol=1e-9):
            continue
        for level in study['levels']:
            if same_mesh(mesh_record(SHIPPED_DENSITIES[part], part), level):
                return np.array(level['compliance'], float)
    return None


def _fea(args):
    part, point = args
    return compliance_of(part, point).matrix


def direct_fea(design, workers=2, executor=None):
    """(C_RA, C_FH) by FEA at ``design`` (tr_m, alpha_deg, lf_m, tf_m), the shipped ones
    where the convergence studies hold them, the others computed (two processes).

    With ``executor`` (a ProcessPoolExecutor), returns at once a callable that waits for the
    solutions and gives the pair, so other work runs meanwhile."""
    points = {'RA': tuple(design[:2]), 'FH': tuple(design[2:])}
    out = {part: shipped_fea(part, point) for part, point in points.items()}
    todo = [(part, points[part]) for part in points if out[part] is None]
    own = executor is None and todo
    ex = concurrent.futures.ProcessPoolExecutor(max_workers=min(workers, len(todo))) \
        if own else executor
    futures = {part: ex.submit(_fea, (part, point)) for part, point in todo}

    def result():
        try:
            for part, future in futures.items():
                out[part] = future.result()
        finally:
            if own:
                ex.shutdown()
        return out['RA'], out['FH']
    return result if executor is not None else result()


def fea_comparison(model, design, c_ra=None, c_fh=None):
    """The stage at ``design`` from the surrogate and from direct FEA of its parts: the
    entries the frequencies and the tilt depend on, each (surrogate, FEA, relative diff)."""
    if c_ra is None:
        c_ra, c_fh = direct_fea(design)
    s = model.analyse(design)
    f = analyse_stage(c_ra, c_fh, design[2], model.layout)
    rows = {}
    for k, name in enumerate(('k_x', 'k_y', 'k_z', 'k_θx', 'k_θy', 'k_θz')):
        rows[name] = (s.k_stage[k, k], f.k_stage[k, k])
    rows['k_x-θy'] = (s.k_stage[0, 4], f.k_stage[0, 4])
    rows['k_y-θx'] = (s.k_stage[1, 3], f.k_stage[1, 3])
    rows['tilt per stack volt'] = (s.gain_rad_per_stack_volt, f.gain_rad_per_stack_volt)
    for a in s.modes:  # paired by name: a degenerate pair (x, y) comes in either order
        rows[f'f {a.name}'] = (a.frequency_hz, f.mode(a.name).frequency_hz)
    return {name: (a, b, (a - b) / b) for name, (a, b) in rows.items()}, s, f


SENSITIVITY_FIELDS = ('fm_arm_m', 'plate_side_m', 'plate_thickness_m', 'antenna_radius_m',
                      'antenna_height_m', 'stack_stiffness')


def _figures(result):
    return {'tilt_range_mrad': result.tilt_rad * 1e3,
            'first_frequency_hz': result.first_frequency_hz,
            'tilt_frequency_hz': result.tilt_mode().frequency_hz,
            'loaded_tilt_frequency_hz': result.tilt_mode(loaded=True).frequency_hz}


def _perturbed(layout, name, factor):
    if name == 'stack_stiffness':
        return dataclasses.replace(layout, stack=dataclasses.replace(
            layout.stack, stiffness_n_per_m=layout.stack.stiffness_n_per_m * factor))
    return dataclasses.replace(layout, **{name: getattr(layout, name) * factor})


def sensitivity(c_ra, c_fh, lf_m, layout=DEFAULT_LAYOUT, step=0.05):
    """Per assumed stage dimension (and the stack's datasheet stiffness): the elasticity
    d ln(figure) / d ln(dimension) of each Table 2 figure, by central differences of +-step."""
    out = {}
    for name in SENSITIVITY_FIELDS:
        up = _figures(analyse_stage(c_ra, c_fh, lf_m, _perturbed(layout, name, 1 + step)))
        down = _figures(analyse_stage(c_ra, c_fh, lf_m, _perturbed(layout, name, 1 - step)))
        out[name] = {k: (math.log(up[k]) - math.log(down[k]))
                     / (math.log(1 + step) - math.log(1 - step)) for k in up}
    return out


PART_ASSUMED = ('stack_height_m', 'output_block_length_m', 'output_block_height_m')
"""The parts' assumed dimensions (``geometry.ASSUMED``) that the part sensitivity varies: all
three shape the RA only (the FH has none)."""


def _perturbed_ra(args):
    """The RA's FEA compliance at ``point`` with one assumed dimension scaled, in a worker
    process (``geometry.ASSUMED`` is read when a mesh is built; restored afterwards)."""
    name, factor, point = args
    from . import geometry
    original = geometry.ASSUMED[name]
    geometry.ASSUMED[name] = original * factor
    try:
        return compliance_of('RA', point).matrix
    finally:
        geometry.ASSUMED[name] = original


def part_sensitivity(step=0.05, workers=2, layout=DEFAULT_LAYOUT):
    """Per part assumption (PART_ASSUMED): the elasticity of each Table 2 figure, by central
    differences of +-``step`` on FEA of the RA at Table 2's point (the FH's shipped FEA
    unchanged). Six RA solutions, about a minute each on a loaded 2-core machine."""
    table2 = [TABLE2[n] for n in VARIABLES]
    c_ra0, c_fh = direct_fea(np.array(table2))
    jobs = [(name, 1 + sign * step, tuple(table2[:2])) for name in PART_ASSUMED
            for sign in (1, -1)]
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as ex:
        results = list(ex.map(_perturbed_ra, jobs))
    out = {}
    for k, name in enumerate(PART_ASSUMED):
        up = _figures(analyse_stage(results[2 * k], c_fh, table2[2], layout))
        down = _figures(analyse_stage(results[2 * k + 1], c_fh, table2[2], layout))
        out[name] = {f: (math.log(up[f]) - math.log(down[f]))
                     / (math.log(1 + step) - math.log(1 - step)) for f in up}
    return out


def tilt_model_paths(result, loaded, damping_ratio=DAMPING_RATIO):
    """The four paths of Eq. 27's form from the stage model (``ModelPath`` each): the gain
    from the push-pull tilt per volt of u (x AMPLIFIER_GAIN), the tilt mode's frequency
    (``StageResult.tilt_mode``: the lowest carrying 10 % or more of the static tilt; by
    symmetry the y axis's is the same), the assumed damping."""
    gain = result.gain_rad_per_stack_volt * AMPLIFIER_GAIN * 1e6
    frequency = result.tilt_mode(loaded).frequency_hz
    scale = {'xx': 1.0, 'xy': CROSS_COUPLING['xy'], 'yx': CROSS_COUPLING['yx'], 'yy': 1.0}
    return {name: ModelPath(gain * factor, frequency, damping_ratio, 0.0)
            for name, factor in scale.items()}


def tilt_model_file(result, design, loaded, damping_ratio=DAMPING_RATIO,
                    source=None) -> StageModelFile:
    """The design's tilt dynamics as a stage model (``pos_stage_model.model_file``, the
    format's one home: ``write_model_file`` writes it, the plant and the controllers read
    it), with where it came from in ``source``."""
    names = dict(zip(VARIABLES, (float(v) for v in design), strict=True))
    tilt, dominant = result.tilt_mode(loaded), result.dominant_tilt_mode(loaded)
    src = {'design': ', '.join(f'{k}={v:.6g}' for k, v in names.items()),
           'generator': 'python -m pos_design.design (make design)',
           'damping_ratio': f'{damping_ratio} (assumed)',
           'tilt_mode': f'{tilt.frequency_hz:.5g} Hz, {100 * tilt.tilt_share:.1f} % of the '
                        'static tilt',
           'dominant_tilt_mode': f'{dominant.frequency_hz:.5g} Hz, '
                                 f'{100 * dominant.tilt_share:.1f} % of the static tilt'}
    src.update(source or {})
    return StageModelFile(tilt_model_paths(result, loaded, damping_ratio), bool(loaded), src)


def _fmt(x, digits=4):
    return f'{x:.{digits}g}'


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m pos_design.design', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--docs', default=None, help='docs/design.md to write (markers)')
    parser.add_argument('--figures', default=None, help='folder for the PNG figures')
    parser.add_argument('--models', default=None, help='folder for the model files')
    parser.add_argument('--no-fea-optimum', action='store_true',
                        help='skip the direct FEA of the optimum (~1 min)')
    parser.add_argument('--part-sensitivity', action='store_true',
                        help='only the sensitivity to the parts\' assumed dimensions (six RA '
                             'FEA solutions, minutes): printed, and written to --docs in its '
                             'own marked section')
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    from . import design_report
    if args.docs:       # a page without its markers is refused before minutes of work
        markers = ((design_report.BEGIN_PARTS, design_report.END_PARTS)
                   if args.part_sensitivity else (design_report.BEGIN, design_report.END))
        try:
            check_marked_page(args.docs, *markers)
        except (OSError, ValueError) as exc:
            print(f'design: --docs {args.docs}: {exc}', file=sys.stderr)
            return 2
    if args.part_sensitivity:
        sens = part_sensitivity()
        for name, e in sens.items():
            print(f'part_sensitivity_{name}=' + ','.join(f'{k}:{v:+.3f}' for k, v in e.items()))
        if args.docs:
            design_report.write_part_sensitivity(sens, args.docs)
        print(f'design_wall_s={time.perf_counter() - t0:.1f}')
        return 0
    try:
        results = run(not args.no_fea_optimum)
    except (DesignDataError, DesignInputError) as exc:
        print(f'design: {exc}', file=sys.stderr)
        return 1
    for name, value in results['lines'].items():
        print(f'{name}={value}')
    if args.figures:
        design_report.figures(results, args.figures)
    if args.models:
        design_report.model_files(results, args.models)
    if args.docs:
        design_report.write_docs(results, args.docs, args.figures)
    print(f'design_wall_s={time.perf_counter() - t0:.1f}')
    return 0


def run(fea_optimum=True):
    """Everything ``make design`` computes, as a mapping (``design_report`` formats it)."""
    ra, fh = PartSurrogate('RA'), PartSurrogate('FH')
    model = DesignModel(ra, fh)
    table2 = np.array([TABLE2[n] for n in VARIABLES])
    res2 = model.analyse(table2)
    figs = _figures(res2)
    pso_runs = [optimise_pso(model, seed=s) for s in range(3)]
    best = max(pso_runs, key=lambda r: r.value)
    with concurrent.futures.ProcessPoolExecutor(max_workers=2) as ex:
        # the optimum's FEA (about a minute) runs while DE and the sensitivity do
        pending = direct_fea(best.x, executor=ex) if fea_optimum else None
        de, de_x = optimise_de(model, seed=0)
        rel = relative_differences(best.x, de_x)
        res_opt = model.analyse(best.x)
        sens = sensitivity(model.ra.compliance([table2[:2]])[0],
                           model.fh.compliance([table2[2:]])[0], table2[2])
        errors = {'RA': ra.validation_errors(), 'FH': fh.validation_errors()}
        sk = max(sklearn_check(ra), sklearn_check(fh))
        c_ra2, c_fh2 = direct_fea(table2)
        cmp2, _, fea2 = fea_comparison(model, table2, c_ra2, c_fh2)
        cmp_opt = fea_comparison(model, best.x, *pending())[0] if fea_optimum else None
    lines = {
        'table2_tilt_range_mrad': _fmt(figs['tilt_range_mrad']),
        'table2_first_frequency_hz': _fmt(figs['first_frequency_hz']),
        'table2_first_mode': '/'.join(m.name for m in res2.modes if math.isclose(
            m.frequency_hz, res2.first_frequency_hz, rel_tol=1e-6)),
        'table2_tilt_frequency_hz': _fmt(figs['tilt_frequency_hz']),
        'table2_loaded_tilt_frequency_hz': _fmt(figs['loaded_tilt_frequency_hz']),
        'table2_loaded_tilt_share_pct': _fmt(100 * res2.tilt_mode(True).tilt_share, 3),
        'table2_loaded_dominant_tilt_frequency_hz': _fmt(
            res2.dominant_tilt_mode(True).frequency_hz),
        'surrogate_max_full_scale_error_pct': _fmt(max(max(e.values())
                                                       for e in errors.values()), 3),
        'surrogate_sklearn_max_difference_pct': f'{sk:.2e}',
        'table2_fea_max_rel_diff_pct': _fmt(100 * max(abs(v[2]) for v in cmp2.values()), 3),
        'optimum_tr_mm': _fmt(best.x[0] * 1e3), 'optimum_alpha_deg': _fmt(best.x[1]),
        'optimum_lf_mm': _fmt(best.x[2] * 1e3), 'optimum_tf_mm': _fmt(best.x[3] * 1e3),
        'optimum_tilt_range_mrad': _fmt(res_opt.tilt_rad * 1e3),
        'optimum_first_frequency_hz': _fmt(res_opt.first_frequency_hz),
        'optimum_on_bounds': ','.join(f'{k}:{v}' for k, v in on_bounds(best.x).items())
        or 'none',
        'frequency_constraint_active': str(
            abs(res_opt.first_frequency_hz - FREQUENCY_BOUND_HZ) < 1e-3 * FREQUENCY_BOUND_HZ),
        'pso_de_max_rel_diff_pct': f'{100 * max(rel.values()):.2e}',
    }
    if cmp_opt is not None:
        lines['optimum_fea_max_rel_diff_pct'] = _fmt(
            100 * max(abs(v[2]) for v in cmp_opt.values()), 3)
    designs = codesign_designs(model, table2, best.x)
    return {'ra': ra, 'fh': fh, 'model': model, 'table2': table2, 'res2': res2,
            'designs': designs,
            'figs': figs, 'errors': errors, 'sklearn_pct': sk, 'cmp2': cmp2, 'fea2': fea2,
            'pso_runs': pso_runs, 'best': best, 'de': de, 'de_x': de_x, 'rel': rel,
            'res_opt': res_opt, 'cmp_opt': cmp_opt, 'sens': sens, 'lines': lines,
            'stack': STACK, 'bounds': EQ23_BOUNDS,
            'full_scale_error': full_scale_error}


if __name__ == '__main__':
    sys.exit(main())

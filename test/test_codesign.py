"""The co-design study (issue 32, item 4): the sweep's settling-time metric against a hand
computation, a case's key following its model file's content, the designs and their model
files, and the study run through ``sweep`` on two designs (ROS-free).

The whole study (13 designs, 3 seeds) is ``make design``'s; its table is docs/design.md's.
"""

import math
import shutil
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from harness import ROOT
from pos_design.codesign import GRID_FRACTIONS, INDEX, codesign_designs, write_designs
from pos_design.surrogate import shipped_surrogate
from pos_design.geometry import TABLE2
from pos_design.optimise import EQ23_BOUNDS, VARIABLES, DesignModel, optimise_pso
from pos_simulation import codesign
from pos_simulation.sweep import case_tasks
from pos_simulation.sweep_cases import settling_time_ms
from pos_simulation.sweep_spec import load_spec
from pos_stage_model.model_file import load_model_file

URAD = 1e-6
SHIPPED = ROOT / 'config' / 'design'


def first_order_step(tau_s, step_at_s=0.01, duration_s=0.1, ts=1e-4, amplitude=200 * URAD):
    """A 200 µrad step on x at ``step_at_s`` and a first-order response with time constant
    ``tau_s``; y stays at 0."""
    n = int(round(duration_s / ts))
    t = np.arange(n) * ts
    reference = np.zeros((n, 2))
    reference[t >= step_at_s - ts / 2, 0] = amplitude
    truth = np.zeros((n, 2))
    after = t >= step_at_s - ts / 2
    truth[after, 0] = amplitude * (1 - np.exp(-(t[after] - t[after][0]) / tau_s))
    return SimpleNamespace(steps=np.arange(n), reference_rad=reference, truth_rad=truth,
                           sample_period_s=ts)


def test_if_a_step_settles_as_a_first_order_lag_then_its_settling_time_is_tau_ln_1_over_3pc():
    tau = 2e-3
    data = first_order_step(tau)
    expected_ms = 1e3 * tau * math.log(1 / 0.03)          # 7.013 ms into the 3 % band
    for axis in ('x', 'both'):
        assert settling_time_ms(data, axis, (0.0, 0.1)) == pytest.approx(expected_ms, abs=0.1)
    assert math.isnan(settling_time_ms(data, 'y', (0.0, 0.1)))       # no step on y
    assert math.isnan(settling_time_ms(data, 'x', (0.02, 0.1)))      # none starts in it
    assert math.isinf(settling_time_ms(data, 'x', (0.0, 0.015)))     # cut before it settles


def test_if_a_model_file_changes_then_its_cases_get_new_keys(tmp_path):
    model = tmp_path / 'stage.yaml'
    shutil.copy(SHIPPED / 'optimum_unloaded.yaml', model)
    spec_path = tmp_path / 'spec.yaml'
    spec_path.write_text(f"""
sweep:
  name: model_key
  experiment: circle_mvstc
  set: {{plant.model_file: {model}}}
  seeds: [1, 2]
  metrics:
    e_urad: {{of: max_abs_error, window_s: [2.0, 4.0]}}
""")
    machine = {'cpu': 'test'}

    def keys():
        return [task.key for task in case_tasks(load_spec(spec_path), machine)]
    before = keys()
    assert keys() == before and len(set(before)) == 2
    text = model.read_text()
    model.write_text(text.replace('damping_ratio: 0.008', 'damping_ratio: 0.009', 1))
    changed = keys()
    assert not set(changed) & set(before)
    model.write_text(text)
    assert keys() == before


@pytest.fixture(scope='module')
def designs():
    """The study's designs from the shipped surrogates and the optimum as make design finds
    it (the best of PSO seeds 0-2)."""
    model = DesignModel(shipped_surrogate('RA'), shipped_surrogate('FH'))
    optimum = max((optimise_pso(model, seed=s) for s in range(3)), key=lambda r: r.value).x
    return model, optimum, codesign_designs(model, [TABLE2[v] for v in VARIABLES], optimum)


def test_the_designs_are_table2_the_optimum_the_two_corners_and_the_grid(designs):
    model, optimum, found = designs
    names = [d.name for d in found]
    assert names[:4] == ['table2', 'optimum', 'stiffest', 'widest']
    assert names[4:] == [f'grid_{i}{j}' for i in (1, 2, 3) for j in (1, 2, 3)]
    corners = [d for d in found if d.name in ('stiffest', 'widest')]
    for d in corners:
        assert all(d.x[k] in EQ23_BOUNDS[v] for k, v in enumerate(VARIABLES))
    # against every corner analysed one at a time (the selection used the batched model)
    import itertools
    every = [model.analyse(np.array(c)) for c in
             itertools.product(*(EQ23_BOUNDS[v] for v in VARIABLES))]
    assert corners[0].result.first_frequency_hz == pytest.approx(
        max(r.first_frequency_hz for r in every), rel=1e-7)
    assert corners[1].result.tilt_rad == pytest.approx(max(r.tilt_rad for r in every),
                                                       rel=1e-7)
    (low, high), (a_low, a_high) = EQ23_BOUNDS['tr_m'], EQ23_BOUNDS['alpha_deg']
    grid = {d.name: d.x for d in found[4:]}
    for i, f_tr in enumerate(GRID_FRACTIONS):
        for j, f_alpha in enumerate(GRID_FRACTIONS):
            x = grid[f'grid_{i + 1}{j + 1}']
            assert x[0] == pytest.approx(low + f_tr * (high - low))
            assert x[1] == pytest.approx(a_low + f_alpha * (a_high - a_low))
            assert list(x[2:]) == list(optimum[2:])


def check_index(folder):
    """Every design of the index in ``folder``: its model files hold its figures."""
    entries = yaml.safe_load((folder / INDEX).read_text())['designs']
    for entry in entries:
        unloaded = load_model_file(folder / entry['unloaded_model'])
        loaded = load_model_file(folder / entry['loaded_model'])
        assert not unloaded.antenna_mounted and loaded.antenna_mounted
        assert unloaded.paths['xx'].natural_frequency_hz == pytest.approx(
            entry['tilt_frequency_hz'], rel=1e-12)
        assert loaded.paths['xx'].natural_frequency_hz == pytest.approx(
            entry['loaded_tilt_frequency_hz'], rel=1e-12)
        assert loaded.paths['xx'].dc_gain_urad_per_v == unloaded.paths['xx'].dc_gain_urad_per_v
    return entries


def test_the_designs_model_files_hold_the_figures_of_their_index(designs, tmp_path):
    _, _, found = designs
    write_designs(found, tmp_path)
    entries = check_index(tmp_path)
    assert [e['name'] for e in entries] == [d.name for d in found]


def test_the_shipped_index_is_what_make_design_writes_now_and_matches_its_files(designs):
    """config/design/ is current: its index holds the designs the code picks today, with
    their figures, and every model file the figures of its entry."""
    _, _, found = designs
    entries = check_index(SHIPPED)
    assert [e['name'] for e in entries] == [d.name for d in found]
    for entry, design in zip(entries, found, strict=True):
        # 1e-4: PSO runs on the surrogate, whose sums BLAS orders by CPU (a last bit may move it).
        assert [entry[v] for v in VARIABLES] == pytest.approx(list(design.x), rel=1e-4)
        for name, value in design.figures().items():
            assert entry[name] == pytest.approx(value, rel=1e-4), (design.name, name)


def small_index(tmp_path, names=('table2', 'optimum')):
    """The shipped index cut to ``names``, beside copies of their model files."""
    entries = yaml.safe_load((SHIPPED / INDEX).read_text())['designs']
    chosen = [e for e in entries if e['name'] in names]
    for e in chosen:
        for key in ('unloaded_model', 'loaded_model'):
            shutil.copy(SHIPPED / e[key], tmp_path / e[key])
    (tmp_path / INDEX).write_text(yaml.safe_dump({'designs': chosen}))
    return tmp_path / INDEX


def test_the_study_runs_each_design_through_sweep_and_the_loaded_stage_settles_slower(
        tmp_path):
    designs = codesign.load_designs(small_index(tmp_path))
    result = codesign.run_codesign(designs, tmp_path / 'out', 'serial', seeds=1,
                                   progress=False)
    stages, dampings = tuple(codesign.STAGES), ('assumed', 'damped')
    assert set(result['cells']) == {(study, d['name'], stage, damping)
                                    for study in codesign.STUDIES for d in designs
                                    for stage in stages for damping in dampings}
    spec = load_spec(tmp_path / 'out' / 'codesign_step_loaded.yaml')
    assert len(spec.cases) == 2 * 2
    for case in spec.cases:
        design = next(d for d in designs if d['name'] == case.columns['design'])
        assert case.overrides['controller']['safety.mode_frequency_hz'] == \
            design['loaded_tilt_frequency_hz']
        assert case.overrides['plant']['antenna_load_at_s'] == 0.0
    for d in designs:      # the antenna's inertia lowers the tilt mode: a slower step
        for damping in dampings:
            unloaded, loaded = (result['cells'][('step', d['name'], stage, damping)]
                                for stage in stages)
            assert len(unloaded.ok) == len(loaded.ok) == 1, (unloaded, loaded)
            assert 0 < unloaded.ok[0] < loaded.ok[0] < 300
    table = codesign.table_markdown(designs, result, 'test')
    rows = [line for line in table.splitlines() if line.startswith('| table2 |')
            or line.startswith('| optimum |')]
    columns = 1 + 8 + len(codesign.STAGES) * len(codesign.STUDIES)
    assert len(rows) == 2 and all(row.count('|') == columns + 1 for row in rows)


def test_if_a_tilt_mode_is_above_nyquist_then_that_stage_is_not_run(tmp_path):
    designs = codesign.load_designs(small_index(tmp_path))
    designs[0]['tilt_frequency_hz'] = 6000.0
    assert codesign.runnable(designs, 'unloaded', 5000.0) == designs[1:]
    assert codesign.runnable(designs, 'loaded', 5000.0) == designs


def test_if_the_designs_or_the_seeds_are_bad_then_one_line_and_exit_2(tmp_path, capsys):
    page = tmp_path / 'design.md'
    page.write_text('no markers\n')
    for argv, text in (([f'--designs={tmp_path}/missing.yaml'], 'make design writes it'),
                       (['--seeds', '0'], '--seeds 0: expected an integer >= 1')):
        assert codesign.main([*argv, '--output', str(tmp_path / 'out'),
                              '--docs', str(page)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith('codesign: ') and text in err and '\n' not in err
    (tmp_path / 'bad.yaml').write_text('designs: [{name: x}]\n')
    assert codesign.main(['--designs', str(tmp_path / 'bad.yaml'), '--quiet',
                          '--output', str(tmp_path / 'out')]) == 2
    assert "design 1 ('x') has no 'role'" in capsys.readouterr().err
    assert page.read_text() == 'no markers\n'


def test_a_cell_shows_the_worst_seed_and_how_many_stopped():
    Cell = codesign.Cell
    assert Cell(3, (1.0, 4.25, 2.0), (), ()).text() == '4.25'
    assert Cell(3, (1.0, math.inf, 2.0), (), ()).text() == 'not settled'
    assert Cell(2, (math.nan, 1.0), (), ()).text() == 'no step'
    assert Cell(3, (), (0.0002, 0.0001, 0.03), ()).text() == 'safe stop at 0.1 ms'
    assert Cell(3, (2.5, 1234.5), (0.0305,), ()).text() == '1234 (1/3 safe stop at 30 ms)'
    assert Cell(2, (1.0,), (), ('diverged',)).text() == 'diverged'

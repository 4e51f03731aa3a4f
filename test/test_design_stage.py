"""The stage model (pos_design.stage) against hand computations: the FM's series combination,
the stack's condensation, the stage's parallel assembly (Eq. 2's diagonal K), rigid-body mass,
a 1-DOF and a 2-DOF modal case, the tilt of Eqs. 5-8; and the batched path against the plain
one on the shipped surrogates; the tilt model file read back by pos_stage_model."""

import math

import numpy as np
import pytest

from pos_design.design import tilt_model_file
from pos_design.optimise import DesignModel
from pos_design.stage import DEFAULT_LAYOUT, fm_compliance, fm_stiffness_with_stack, \
    natural_modes, stage_batch, stage_mass, stage_stiffness, tilt_range
from pos_design.surrogate import shipped_surrogate

L = 0.02


def test_fm_series_compliance_by_hand():
    """A force Fx at the FH's top, l above the RA's top: the RA bends by My = l Fx, so the
    top moves by c_ra,x + l^2 c_ra,thy and turns by l c_ra,thy."""
    cra = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]) * 1e-6
    cra[2, 6] = cra[6, 2] = -2e-6
    cfh = np.diag([10.0, 20.0, 30.0, 40.0, 50.0, 60.0]) * 1e-6
    lfh = 0.009
    c = fm_compliance(cra, cfh, lfh)
    assert c[0, 0] == pytest.approx(10e-6 + 1e-6 + lfh ** 2 * 5e-6, rel=1e-12)
    assert c[1, 1] == pytest.approx(20e-6 + 2e-6 + lfh ** 2 * 4e-6, rel=1e-12)
    assert c[0, 4] == pytest.approx(lfh * 5e-6, rel=1e-12)
    assert c[1, 3] == pytest.approx(-lfh * 4e-6, rel=1e-12)
    assert c[2, 2] == pytest.approx(33e-6, rel=1e-12)
    assert c[2, 6] == pytest.approx(-2e-6, rel=1e-12)
    assert c[5, 5] == pytest.approx(66e-6, rel=1e-12)
    np.testing.assert_allclose(c, c.T)


def test_stack_condensation_by_hand():
    """The port held by a spring kp: the top's compliance is c_zz - c_zs^2 / (c_ss + 1/kp)."""
    c = np.diag([1.0, 1.0, 4.0, 1.0, 1.0, 1.0, 2.0]) * 1e-7
    c[2, 6] = c[6, 2] = -2.5e-7
    kp = 2e7
    k_eff, g = fm_stiffness_with_stack(c, kp)
    assert 1 / k_eff[2, 2] == pytest.approx(4e-7 - 2.5e-7 ** 2 / (2e-7 + 1 / kp), rel=1e-10)
    # the blocked force per metre of free stroke: kp times the top's share of the port's
    # motion, over the series compliance (the top held at q = 0)
    det = 4e-7 * 2e-7 - 2.5e-7 ** 2
    k_ts, k_ss = 2.5e-7 / det, 4e-7 / det
    assert g[2] == pytest.approx(k_ts * kp / (k_ss + kp), rel=1e-10)
    k_free, g_free = fm_stiffness_with_stack(c, 0.0)
    np.testing.assert_allclose(k_free, np.linalg.inv(c[:6, :6]), rtol=1e-10)
    assert not np.any(g_free)


def test_stage_stiffness_is_eq2_for_uncoupled_fms():
    k = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) * 1e5
    ks = stage_stiffness(np.diag(k), L)
    expected = [2 * (k[0] + k[1]), 2 * (k[0] + k[1]), 4 * k[2],
                2 * k[2] * L ** 2 + 2 * (k[3] + k[4]), 2 * k[2] * L ** 2 + 2 * (k[3] + k[4]),
                4 * k[0] * L ** 2 + 4 * k[5]]
    np.testing.assert_allclose(np.diag(ks), expected, rtol=1e-12)
    np.testing.assert_allclose(ks - np.diag(np.diag(ks)), 0.0, atol=1e-9)


def test_plate_mass_matrix_by_hand():
    m = stage_mass(DEFAULT_LAYOUT)
    a, h = DEFAULT_LAYOUT.plate_side_m, DEFAULT_LAYOUT.plate_thickness_m
    mass = 7850.0 * a * a * h
    assert m[0, 0] == pytest.approx(mass)
    assert m[3, 3] == pytest.approx(mass * (a * a + h * h) / 12 + mass * (h / 2) ** 2)
    assert m[5, 5] == pytest.approx(mass * a * a / 6)
    assert m[0, 4] == pytest.approx(mass * h / 2)  # translation x couples with theta_y
    ml = stage_mass(DEFAULT_LAYOUT, antenna=True)
    r, hh = DEFAULT_LAYOUT.antenna_radius_m, DEFAULT_LAYOUT.antenna_height_m
    assert ml[3, 3] - m[3, 3] == pytest.approx(0.970 * (r * r / 4 + hh * hh))


def test_one_dof_modes_and_names():
    k = np.diag([4.0, 9.0, 16.0, 25.0, 36.0, 49.0]) * 1e6
    m = np.eye(6)
    modes = natural_modes(k, m)
    assert [mo.name for mo in modes] == ['x', 'y', 'z', 'θx', 'θy', 'θz']
    for mo, kk in zip(modes, np.diag(k), strict=True):
        assert mo.frequency_hz == pytest.approx(math.sqrt(kk) / (2 * math.pi), rel=1e-12)


def test_two_dof_chain_by_hand():
    """x and theta_y coupled as a two-mass chain: masses m1, m2, springs k1 (ground) and k2
    between; the others far above."""
    m1, m2, k1, k2 = 2.0, 1.0, 3e6, 1e6
    k = np.diag([k1 + k2, 1e12, 1e12, 1e12, k2, 1e12])
    k[0, 4] = k[4, 0] = -k2
    m = np.diag([m1, 1.0, 1.0, 1.0, m2, 1.0])
    # det(K - w^2 M) = 0: m1 m2 w^4 - (m1 k2 + m2 (k1 + k2)) w^2 + k1 k2 = 0
    b = m1 * k2 + m2 * (k1 + k2)
    disc = math.sqrt(b * b - 4 * m1 * m2 * k1 * k2)
    w2 = sorted([(b - disc) / (2 * m1 * m2), (b + disc) / (2 * m1 * m2)])
    modes = natural_modes(k, m)[:2]
    for mo, lam in zip(modes, w2, strict=True):
        assert mo.frequency_hz == pytest.approx(math.sqrt(lam) / (2 * math.pi), rel=1e-10)


def test_tilt_of_eq8_for_an_fm_with_only_z_and_the_port():
    """Uncoupled FMs whose z couples with the port: moment balance on the stage gives
    theta = 2 l g s / (2 K_eff,zz l^2 + k_rot), k_rot the FMs' own rotational stiffness."""
    czz, czs, css = 4e-7, -2.5e-7, 2e-7
    c = np.diag([1e-9, 1e-9, czz, 1e-3, 1e-3, 1e-3, css])
    c[2, 6] = c[6, 2] = czs
    kp = DEFAULT_LAYOUT.stack.stiffness_n_per_m
    k_eff, g = fm_stiffness_with_stack(c, kp)
    q = tilt_range(stage_stiffness(k_eff, L), g, DEFAULT_LAYOUT)
    s = DEFAULT_LAYOUT.stack.d33_m_per_v * 60.0
    det = czz * css - czs ** 2
    k_ts, k_ss = -czs / det, czz / det
    g_z = k_ts * kp / (k_ss + kp)
    kzz = 1 / (czz - czs ** 2 / (css + 1 / kp))
    k_rot = 2 * (1e3 + 1e3)
    assert abs(q[3]) == pytest.approx(2 * L * g_z * s / (2 * kzz * L * L + k_rot), rel=1e-9)


@pytest.fixture(scope='module')
def model():
    return DesignModel(shipped_surrogate('RA'), shipped_surrogate('FH'))


def test_batched_stage_equals_the_plain_one(model):
    rng = np.random.default_rng(7)
    designs = np.column_stack([rng.uniform(0.5e-3, 2e-3, 6), rng.uniform(0, 45, 6),
                               rng.uniform(1e-3, 3e-3, 6), rng.uniform(0.5e-3, 2e-3, 6)])
    tilt, first = stage_batch(model.ra.compliance(designs[:, :2]),
                              model.fh.compliance(designs[:, 2:]), designs[:, 2])
    for k, d in enumerate(designs):
        r = model.analyse(d)
        assert tilt[k] == pytest.approx(r.tilt_rad, rel=1e-7)  # 7 x 7 inverses' round-off
        assert first[k] == pytest.approx(r.first_frequency_hz, rel=1e-7)


def test_tilt_model_file_reads_back(model, tmp_path):
    from pos_stage_model.model_file import load_model_file, write_model_file
    design = np.array([1.16e-3, 10.36, 2.56e-3, 0.5e-3])
    r = model.analyse(design)
    for loaded in (False, True):
        path = tmp_path / f'm{loaded}.yaml'
        write_model_file(path, tilt_model_file(r, design, loaded))
        f = load_model_file(path)
        assert f.antenna_mounted is loaded
        xx = f.paths['xx']
        assert xx.dc_gain_urad_per_v == pytest.approx(r.gain_rad_per_stack_volt * 1e7)
        assert xx.natural_frequency_hz == pytest.approx(r.tilt_mode(loaded).frequency_hz)
        assert f.paths['yy'].natural_frequency_hz == pytest.approx(xx.natural_frequency_hz)


def test_tilt_shares_add_up_to_the_static_tilt(model):
    """The modal expansion K^-1 = sum phi phi^T / omega^2: the modes' terms of the static
    tilt sum to the static solution's, so their shares sum to one; unloaded, the tilt sits
    in the theta_x mode (the rocking mode's share is small)."""
    from pos_design.stage import push_pull_load
    r = model.analyse(np.array([1.16e-3, 10.36, 2.56e-3, 0.5e-3]))
    for loaded in (False, True):
        modes = r.modes_loaded if loaded else r.modes
        assert sum(m.tilt_share for m in modes) == pytest.approx(1.0, abs=1e-9)
    assert r.tilt_mode().name == 'θx' and r.tilt_mode().tilt_share > 0.9
    k_eff, g = fm_stiffness_with_stack(r.c_fm, DEFAULT_LAYOUT.stack.stiffness_n_per_m)
    q = np.linalg.solve(r.k_stage, push_pull_load(g, DEFAULT_LAYOUT))
    assert abs(q[3]) == pytest.approx(r.tilt_rad, rel=1e-9)


def test_if_the_design_is_table2_then_its_fea_is_the_convergence_studys_shipped_level():
    """make design's direct-FEA check at Table 2 reads the shipped density's level of the
    convergence studies (both parts study Table 2), not a fresh solve: the same matrix as
    the study's record at the shipped mesh."""
    from pos_design import data
    from pos_design.design import shipped_fea
    for part, point in (('RA', (1.16e-3, 10.36)), ('FH', (2.56e-3, 0.5e-3))):
        found = shipped_fea(part, point)
        assert found is not None, part
        studies = [s for s in data.load('convergence')['studies']
                   if s['part'] == part and np.allclose(s['point'], point, rtol=1e-9)]
        assert any(np.array_equal(found, np.array(level['compliance'], float))
                   for study in studies for level in study['levels'])

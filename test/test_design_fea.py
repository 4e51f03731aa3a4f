"""The flexure FEA (pos_design) against closed forms and its own data, at the shipped element
order and density: a slender cantilever (L^3 / 3EI), a wide leaf hinge (L / E'I with the plate
modulus), the patch test, the library's own elasticity form, reciprocity and positive
definiteness of a part's compliance, and the shipped training data with their provenance."""

import numpy as np
import pytest
import skfem

from pos_design import data
from pos_design.errors import DesignInputError
from pos_design.fea import STEEL, Interface, part_compliance, reference_stiffness_matrix, \
    scalar_basis, solve_displacement, stiffness_matrix
from pos_design.design_data import compare_with_shipped, mesh_record, same_mesh
from pos_design.geometry import GEOMETRY_VERSION, SHIPPED_DENSITIES, TABLE2, FlexureHinge, \
    MeshDensity, RhombicAmplifier, box_mesh
from pos_design.parts import fh_compliance, grid_points, ra_compliance, validation_points


def _clamped_beam(length_m, width_m, thick_m, density=SHIPPED_DENSITIES['FH']):
    """A box along z, thin in y, clamped at z = 0, loaded through its rigid end z = L; meshed
    as the FH's leaves are (graded towards both ends, where the free surface meets the clamp
    and the rigid face)."""
    mesh = box_mesh((width_m, thick_m, length_m), density, thin_axis=1, graded_axis=2)
    clamped = mesh.facets_satisfying(lambda x: np.isclose(x[2], 0.0), boundaries_only=True)
    loaded = mesh.facets_satisfying(lambda x: np.isclose(x[2], length_m), boundaries_only=True)
    return part_compliance(mesh, clamped, loaded, np.array([0.0, 0.0, length_m]))


def test_slender_cantilever_tip_compliance_is_l3_over_3ei():
    # L/t = 20: shear adds 0.2 % to Euler-Bernoulli; the 3D clamp takes off about as much.
    L, b, t = 20e-3, 2e-3, 1e-3
    c = _clamped_beam(L, b, t).matrix
    inertia = b * t ** 3 / 12
    np.testing.assert_allclose(c[1, 1], L ** 3 / (3 * STEEL.E_pa * inertia), rtol=0.02)
    # and the rotation per end moment, L / EI, the same beam
    np.testing.assert_allclose(c[3, 3], L / (STEEL.E_pa * inertia), rtol=0.02)


def test_wide_leaf_hinge_rotational_compliance_uses_the_plate_modulus():
    # L/t = 10, b/t = 20, b = 2 L: the clamps hold the leaf's anticlastic curvature off, so the
    # leaf bends as a plate (E' = E / (1 - nu^2)), 9 % stiffer than the beam value.
    L, b, t = 5e-3, 10e-3, 0.5e-3
    c = _clamped_beam(L, b, t).matrix
    plate = STEEL.E_pa / (1 - STEEL.nu ** 2)
    theta_per_moment = L / (plate * b * t ** 3 / 12)
    np.testing.assert_allclose(c[3, 3], theta_per_moment, rtol=0.03)
    assert abs(c[3, 3] / (L / (STEEL.E_pa * b * t ** 3 / 12)) - 1) > 0.05


def test_patch_test_reproduces_a_uniform_strain_on_distorted_elements():
    mesh = skfem.MeshHex.init_tensor(*(np.linspace(0, 1e-3, 4),) * 3)
    rng = np.random.default_rng(7)
    interior = np.nonzero(np.all((mesh.p > 1e-9) & (mesh.p < 1e-3 - 1e-9), axis=0))[0]
    mesh = skfem.MeshHex(mesh.p + np.isin(np.arange(mesh.p.shape[1]), interior)
                         * rng.uniform(-1e-4, 1e-4, mesh.p.shape), mesh.t)
    strain = np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.4], [0.25, 0.0, 0.7]]) * 1e-3

    def linear(x):
        return strain @ x + np.array([[1e-6], [-2e-6], [3e-6]])

    basis, u = solve_displacement(mesh, STEEL, linear)
    exact = linear(basis.doflocs)
    # displacements of a few micrometres, reproduced to round-off (7e-21 m when written)
    np.testing.assert_allclose(u.reshape(-1, 3).T, exact, rtol=0, atol=1e-18)


def test_fast_assembly_is_the_librarys_linear_elasticity_form():
    mesh = box_mesh((2e-3, 1e-3, 3e-3), MeshDensity(1e-3, 2), thin_axis=1)
    fast = stiffness_matrix(scalar_basis(mesh), STEEL)
    reference = reference_stiffness_matrix(mesh, STEEL)
    assert abs(fast - reference).max() <= 1e-13 * abs(reference).max()


def test_corner_layers_split_a_graded_ends_element_geometrically():
    plain = MeshDensity(1e-3, 2).spacing(2e-3, 0.25e-3, 0.25e-3)
    layered = MeshDensity(1e-3, 2, corner_layers=2, corner_ratio=0.3).spacing(
        2e-3, 0.25e-3, 0.25e-3)
    h0, h1 = plain[1], plain[-1] - plain[-2]
    # nodes at h r^2 and h r from each end, the rest of the grading unchanged
    np.testing.assert_allclose(layered[1:3], [0.09 * h0, 0.3 * h0], rtol=1e-12)
    np.testing.assert_allclose(layered[-3:-1], plain[-1] - [0.3 * h1, 0.09 * h1], rtol=1e-12)
    assert np.setdiff1d(layered, plain).size == 4
    assert np.isin(plain, layered).all()
    # an ungraded end and a density without layers are left alone
    assert np.array_equal(MeshDensity(1e-3, 2, 3).spacing(2e-3), MeshDensity(1e-3, 2).spacing(2e-3))


def _two_pieces(x_low, y_low, x_up, y_up, z):
    """A box of two tensor pieces meeting at z[1] without shared nodes, as the FH's are."""
    low = skfem.MeshHex.init_tensor(x_low, y_low, np.linspace(z[0], z[1], 3))
    up = skfem.MeshHex.init_tensor(x_up, y_up, np.linspace(z[1], z[2], 3))
    return skfem.MeshHex(np.hstack([low.p, up.p]), np.hstack([low.t, up.t + low.p.shape[1]]))


FINE = np.array([0.0, 0.1e-3, 0.25e-3, 0.6e-3, 1.0e-3])
SUB = FINE[[0, 2, 4]]  # a coarse grid whose every line is one of FINE's


def test_a_tie_between_nested_grids_passes_the_patch_test():
    # the lower piece fine in x, the upper fine in y, tied on the grid both contain: a linear
    # field lies in the tied space, so it is reproduced to round-off through the tie
    mesh = _two_pieces(FINE, SUB, SUB, FINE, np.array([0.0, 1e-3, 2e-3]))
    strain = np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.4], [0.25, 0.0, 0.7]]) * 1e-3

    def linear(x):
        return strain @ x + np.array([[1e-6], [-2e-6], [3e-6]])

    basis, u = solve_displacement(mesh, STEEL, linear,
                                  interfaces=[Interface(1e-3, tuple(SUB), tuple(SUB))])
    np.testing.assert_allclose(u.reshape(-1, 3).T, linear(basis.doflocs), rtol=0, atol=1e-18)


def test_a_tie_between_identical_grids_is_the_conforming_mesh():
    # two pieces with the same grids, tied on that whole grid, are the one-piece mesh exactly
    z = np.array([0.0, 1e-3, 2e-3])
    x = FINE - FINE[-1] / 2
    tied = _two_pieces(x, x, x, x, z)
    whole = skfem.MeshHex.init_tensor(x, x, np.linspace(0.0, 2e-3, 5))

    def solve(mesh, interfaces):
        clamped = mesh.facets_satisfying(lambda p: np.isclose(p[2], 0.0), boundaries_only=True)
        loaded = mesh.facets_satisfying(lambda p: np.isclose(p[2], 2e-3), boundaries_only=True)
        return part_compliance(mesh, clamped, loaded, np.array([0.0, 0.0, 2e-3]),
                               interfaces=interfaces).matrix

    c = solve(tied, [Interface(1e-3, tuple(x), tuple(x))])
    assert data.max_normalised_difference(c, solve(whole, ())) < 1e-9
    # untied, nothing carries the load across the plane: the upper piece floats (a singular
    # system, whose 'compliance' is round-off blown up by 10^18 or more)
    assert not np.abs(solve(tied, ())).max() < 1e6 * np.abs(c).max()


def test_the_fh_mesh_grades_each_piece_only_where_its_leaf_is():
    fh = FlexureHinge(0.5e-3, 0.5e-3)
    density = SHIPPED_DENSITIES['FH']
    mesh = fh.mesh(density, quarter=True)
    (face,) = fh.interfaces(density, quarter=True)
    centre = mesh.p[:, mesh.t].mean(axis=1)
    low, up = centre[2] < face.z_m, centre[2] > face.z_m
    assert low.sum() + up.sum() == mesh.t.shape[1]
    lines = [[np.unique(mesh.p[a, mesh.t[:, side]]).size for a in (0, 1)] for side in (low, up)]
    # lower piece: many x lines (graded towards the lower leaf's surface), few y lines; the
    # upper piece the other way round; the tie's grid is the coarse one both contain
    assert lines[0][0] > 2 * lines[0][1] and lines[1][1] > 2 * lines[1][0]
    assert len(face.x_nodes) == lines[0][1] and len(face.y_nodes) == lines[1][0]


COARSE = MeshDensity(2e-3, 1)


@pytest.fixture(scope='module')
def fh_table2():
    return fh_compliance(TABLE2['lf_m'], TABLE2['tf_m'], density=COARSE)


@pytest.fixture(scope='module')
def fh_stout_whole():
    # the whole mesh (no symmetry used), so reciprocity is the solver's, not the assembly's
    return fh_compliance(3e-3, 3e-3, density=COARSE, quarter=False)


def test_the_quarter_model_by_symmetry_gives_the_whole_models_compliance(fh_stout_whole):
    quarter = fh_compliance(3e-3, 3e-3, density=COARSE, quarter=True)
    assert data.max_normalised_difference(quarter.matrix, fh_stout_whole.matrix) < 1e-9
    np.testing.assert_allclose(quarter.volume_m3, fh_stout_whole.volume_m3, rtol=1e-12)


def test_the_ra_quarter_model_keeps_the_stack_port_and_its_couplings():
    density = MeshDensity(3e-3, 1)
    whole = ra_compliance(1.5e-3, 20.0, density=density, quarter=False).matrix
    quarter = ra_compliance(1.5e-3, 20.0, density=density, quarter=True).matrix
    assert data.max_normalised_difference(quarter, whole) < 1e-9
    # pushing the seats apart pulls the top block down (the rhombus closes): C[z, stack] < 0
    assert whole[2, 6] < 0 and whole[6, 6] > 0


def test_a_parts_compliance_is_symmetric_and_positive_definite(fh_stout_whole):
    c = fh_stout_whole.matrix
    scale = np.sqrt(np.outer(np.diag(c), np.diag(c)))
    assert np.max(np.abs(c - c.T) / scale) < 1e-9
    assert np.linalg.eigvalsh(0.5 * (c + c.T)).min() > 0


def test_the_fh_bends_in_its_leaves_about_both_axes(fh_table2):
    # Each leaf (lf x tf x bf) is far more compliant about its own axis than anything else:
    # theta_x and theta_y dominate the rotations, theta_z (torsion of both) and z follow.
    c = fh_table2.matrix
    lf, tf, bf = TABLE2['lf_m'], TABLE2['tf_m'], 5e-3
    leaf = lf / (STEEL.E_pa * bf * tf ** 3 / 12)
    for k in (3, 4):
        assert 0.7 * leaf < c[k, k] < 1.3 * leaf
    assert c[5, 5] < c[3, 3]


def test_shipped_training_data_carry_their_provenance_and_the_grid():
    for part in ('RA', 'FH'):
        shipped = data.load(part)
        prov = shipped['provenance']
        for key in ('geometry_version', 'mesh', 'element', 'libraries', 'generated_utc',
                    'material', 'solver'):
            assert key in prov, key
        assert len(shipped['training']) == 25 and len(shipped['validation']) == 9
        # Table 1's grid, and the seeded Latin hypercube drawn again gives the same points
        assert [tuple(r['point']) for r in shipped['training']] == grid_points(part)
        np.testing.assert_allclose([r['point'] for r in shipped['validation']],
                                   validation_points(part), rtol=1e-15)
        assert prov['geometry_version'] == GEOMETRY_VERSION
        # made with the part's shipped mesh
        assert same_mesh(prov['mesh'], mesh_record(SHIPPED_DENSITIES[part], part))
        for row in shipped['training'] + shipped['validation']:
            c = np.asarray(row['compliance'])
            assert np.all(np.diag(c) > 0)


def test_the_data_check_compares_a_file_made_with_the_same_mesh_and_only_that():
    # the RA's file predates the corner-layer fields; regenerated now it records them (as none)
    shipped = data.load('RA')
    fresh = dict(shipped, provenance=dict(shipped['provenance'],
                                          mesh=mesh_record(SHIPPED_DENSITIES['RA'], 'RA')))
    assert compare_with_shipped('RA', fresh, shipped) == (0.0, [])
    other = dict(fresh, provenance=dict(fresh['provenance'],
                                        mesh=mesh_record(SHIPPED_DENSITIES['FH'], 'FH')))
    worst, apart = compare_with_shipped('RA', other, shipped)
    assert worst is None and len(apart) == 1
    # the same sizes laid out by another rule are another mesh
    relaid = dict(fresh, provenance=dict(fresh['provenance'],
                                         mesh=dict(fresh['provenance']['mesh'], layout=2)))
    worst, apart = compare_with_shipped('RA', relaid, shipped)
    assert worst is None and len(apart) == 1


def test_one_shipped_point_is_reproduced_by_recomputing_it():
    shipped = data.load('FH')
    row = shipped['training'][-1]  # the stoutest hinge: the smallest mesh
    fresh = fh_compliance(*row['point']).matrix
    assert data.max_normalised_difference(fresh, np.asarray(row['compliance'])) < 1e-3


def test_a_dimension_outside_table_1_is_refused_with_its_name():
    with pytest.raises(DesignInputError, match='tr_m'):
        RhombicAmplifier(0.2e-3, 10.0)
    with pytest.raises(DesignInputError, match='alpha_deg'):
        RhombicAmplifier(1e-3, 50.0)
    with pytest.raises(DesignInputError, match='tf_m'):
        FlexureHinge(1e-3, 4e-3)

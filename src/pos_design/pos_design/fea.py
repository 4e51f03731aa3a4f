"""Linear-elastic finite elements of a flexure part and its compliance at a rigid loading face.

Assembly is scikit-fem's: ``linear_elasticity(*lame_parameters(E, nu))`` on
``ElementVector(ElementHex2())`` (triquadratic, 27-node hexahedra; first-order elements lock in
thin legs), 3 x 3 x 3 Gauss points per element (``intorder=4``, exact for the stiffness of a
parallelepiped element).

The loading face is made rigid by master-slave elimination: every degree of freedom on it is the
rigid motion of the face's reference point ``x_ref``,

    u(x) = U + Theta x (x - x_ref),

written as a sparse transformation ``u = T q`` with ``q`` = (free DOFs, U, Theta). The clamped
face's DOFs are zero. Unit forces and moments on the six master DOFs give the compliance
directly: with the generalised load vectors ``F`` (columns), ``C = F^T (T^T K T)^-1 F``, the
reference point's displacements and rotations per unit load. A further load (the stack's push on
its seats) adds a column to ``F`` and a row and column to ``C``, its work-conjugate displacement.

A mesh may be made of conforming pieces whose grids differ, joined on a plane ``z = z_m``
(:class:`Interface`): there both pieces' DOFs are the triquadratic interpolant of one coarse
grid's nodal values (each coarse grid line is a grid line of both pieces, so the interpolant lies
in both pieces' trace spaces and the joined field is continuous: a conforming, exact tie, the
same master-slave elimination as the rigid face's).

Units: SI throughout (m, N, rad): translations per force m/N, rotations per moment rad/(N m),
the cross terms m/(N m) = rad/N.
"""

from dataclasses import dataclass
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import skfem
from skfem.models.elasticity import lame_parameters, linear_elasticity

from .errors import DesignInputError

__all__ = ['Material', 'STEEL', 'INTORDER', 'SOLVER', 'element', 'scalar_basis',
           'stiffness_matrix', 'reference_stiffness_matrix', 'Compliance', 'part_compliance',
           'seat_push_load', 'solve_displacement', 'SYMMETRY_CLASSES', 'Interface']

INTORDER = 4
SCALAR_ELEMENT = skfem.ElementHex2
SOLVER = ('scipy.sparse.linalg.splu (SuperLU, MMD_AT_PLUS_A ordering, symmetric mode: '
          'diagonal pivots)')


@dataclass(frozen=True)
class Material:
    """An isotropic linear-elastic material.

    Parameters
    ----------
    E_pa : float > 0
        Young's modulus [Pa].
    nu : float in (-1, 0.5)
        Poisson's ratio [-].
    rho_kg_m3 : float > 0
        Density [kg/m^3].
    source : str
        Where the numbers come from.
    """

    E_pa: float
    nu: float
    rho_kg_m3: float
    source: str = ''

    def __post_init__(self):
        if not self.E_pa > 0:
            raise DesignInputError(f'Material.E_pa = {self.E_pa!r} must be > 0')
        if not -1.0 < self.nu < 0.5:
            raise DesignInputError(f'Material.nu = {self.nu!r} must lie in (-1, 0.5)')
        if not self.rho_kg_m3 > 0:
            raise DesignInputError(f'Material.rho_kg_m3 = {self.rho_kg_m3!r} must be > 0')


# The paper's FEA used ANSYS's solid45 and "the material constant of steel"; ANSYS's own
# engineering-data default "Structural Steel" is E = 200 GPa, nu = 0.3, rho = 7850 kg/m^3 (also
# the textbook values for carbon steel). Every compliance scales exactly as 1/E.
STEEL = Material(E_pa=200e9, nu=0.3, rho_kg_m3=7850.0,
                 source='ANSYS Engineering Data default "Structural Steel" '
                        '(E = 200 GPa, nu = 0.3, rho = 7850 kg/m^3)')


def element():
    """The element of every model here: vector triquadratic hexahedron."""
    return skfem.ElementVector(SCALAR_ELEMENT())


def scalar_basis(mesh):
    """The scalar triquadratic basis the vector DOFs are built on (vector DOF = 3 i + c)."""
    return skfem.Basis(mesh, SCALAR_ELEMENT(), intorder=INTORDER)


def stiffness_matrix(basis, material):
    """Elasticity stiffness on the vector space of ``basis`` (scalar Hex2), DOF 3 i + c.

    The same bilinear form as scikit-fem's ``linear_elasticity(*lame_parameters(E, nu))`` on
    ``ElementVector(ElementHex2())`` (the tests check it entry by entry), assembled as the six
    scalar forms G_ab = int d_a phi_i d_b phi_j:

        K_ab = lambda G_ab + mu G_ba + mu delta_ab (G_00 + G_11 + G_22),

    which is ten times faster than evaluating the vector form's 81 x 81 basis pairs.
    """
    lam, mu = lame_parameters(material.E_pa, material.nu)
    G = {}
    for a in range(3):
        for b in range(a, 3):
            G[a, b] = skfem.BilinearForm(
                lambda u, v, w, a=a, b=b: v.grad[a] * u.grad[b]).assemble(basis)
    for a in range(3):
        for b in range(a):
            G[a, b] = G[b, a].T
    trace = G[0, 0] + G[1, 1] + G[2, 2]
    K = None
    for a in range(3):
        for b in range(3):
            block = lam * G[a, b] + mu * G[b, a] + (mu * trace if a == b else 0)
            unit = sp.csr_matrix(([1.0], ([a], [b])), shape=(3, 3))
            term = sp.kron(block, unit, format='csr')
            K = term if K is None else K + term
    return K.tocsr()


def reference_stiffness_matrix(mesh, material):
    """scikit-fem's own ``linear_elasticity`` on ``ElementVector(ElementHex2())`` (slow; the
    check of :func:`stiffness_matrix`)."""
    basis = skfem.Basis(mesh, element(), intorder=INTORDER)
    return linear_elasticity(*lame_parameters(material.E_pa, material.nu)).assemble(basis)


def _vector_dofs(basis, facets):
    """Scalar DOFs on ``facets``, their locations (3, n) and the vector DOFs (3, n)."""
    i = basis.get_dofs(facets).all()
    return i, basis.doflocs[:, i], 3 * i[None, :] + np.arange(3)[:, None]


@dataclass(frozen=True)
class Interface:
    """A plane ``z = z_m`` where two conforming pieces of a mesh with different grids meet.

    The pieces do not share nodes there; their DOFs on the plane are tied to the triquadratic
    interpolant of the nodal values on the coarse grid ``x_nodes x y_nodes`` (the vertex
    coordinates [m]; each must be a subset of both pieces' grid lines on the plane, so the tie is
    conforming). The elements below the plane form one piece, those above the other.

    Parameters
    ----------
    z_m : float
        The plane [m].
    x_nodes, y_nodes : increasing sequences of float
        The coarse grid's vertex coordinates [m], spanning the pieces' faces on the plane.
    """

    z_m: float
    x_nodes: tuple
    y_nodes: tuple


def _quadratic_weights(s, nodes):
    """1D quadratic Lagrange weights at points ``s`` on the grid of vertices ``nodes``: the
    indices (3, k) into the interleaved vertex/mid-point node line and their weights (3, k)."""
    g = np.asarray(nodes, dtype=float)
    if np.any(s < g[0] - 1e-12) or np.any(s > g[-1] + 1e-12):
        raise DesignInputError(f'Interface: a tied node lies outside the coarse grid '
                               f'[{g[0]}, {g[-1]}] m')
    i = np.clip(np.searchsorted(g, s, side='right') - 1, 0, g.size - 2)
    t = (s - g[i]) / (g[i + 1] - g[i])
    w = np.stack([2 * (t - 0.5) * (t - 1), -4 * t * (t - 1), 2 * t * (t - 0.5)])
    return 2 * i + np.arange(3)[:, None], w


def _interface_ties(basis, interfaces):
    """The tie of every interface as vector DOFs: slaves (k,), the interpolation P (k x 3 nv,
    sparse) onto the coarse grids' nodal values and their locations (3, nv)."""
    if not interfaces:
        return np.zeros(0, dtype=np.int64), sp.csr_matrix((0, 0)), np.zeros((3, 0))
    x = basis.doflocs
    centre_z = basis.mesh.p[2, basis.mesh.t].mean(axis=0)
    slaves, blocks, locs, offset = [], [], [], 0
    for face in interfaces:
        on_plane = np.abs(x[2] - face.z_m) < 1e-12
        qx = _node_line(face.x_nodes)
        qy = _node_line(face.y_nodes)
        rows, cols, vals, side_dofs = [], [], [], []
        for side in (centre_z < face.z_m, centre_z > face.z_m):
            dofs = np.unique(basis.element_dofs[:, side])
            side_dofs.append(dofs[on_plane[dofs]])
        tied = np.concatenate(side_dofs)
        if side_dofs[0].size == 0 or side_dofs[1].size == 0:
            raise DesignInputError(f'Interface at z = {face.z_m} m: no piece on one side')
        ix, wx = _quadratic_weights(x[0, tied], face.x_nodes)
        iy, wy = _quadratic_weights(x[1, tied], face.y_nodes)
        for a in range(3):
            for b in range(3):
                rows.append(np.arange(tied.size))
                cols.append(ix[a] * qy.size + iy[b])
                vals.append(wx[a] * wy[b])
        P = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(tied.size, qx.size * qy.size))
        P.eliminate_zeros()
        gx, gy = np.meshgrid(qx, qy, indexing='ij')
        locs.append(np.vstack([gx.ravel(), gy.ravel(), np.full(gx.size, face.z_m)]))
        slaves.append(tied)
        blocks.append(sp.hstack([sp.csr_matrix((tied.size, offset)), P]))
        offset += qx.size * qy.size
    width = offset
    P = sp.vstack([sp.hstack([b, sp.csr_matrix((b.shape[0], width - b.shape[1]))])
                   for b in blocks]).tocsr()
    slaves = np.concatenate(slaves)
    # vector DOFs: component c of scalar DOF i is 3 i + c, likewise for the coarse nodes
    return ((3 * slaves[:, None] + np.arange(3)).ravel(),
            sp.kron(P, sp.identity(3), format='csr'), np.hstack(locs))


def _node_line(nodes):
    """Vertices and mid-points of a 1D grid, interleaved (the quadratic element's node line)."""
    g = np.asarray(nodes, dtype=float)
    line = np.empty(2 * g.size - 1)
    line[0::2] = g
    line[1::2] = 0.5 * (g[1:] + g[:-1])
    return line


def _skew_rows(r):
    """Coefficients of Theta in (Theta x r) per component: rows[c][k] multiplies Theta_k."""
    rx, ry, rz = r
    zero = np.zeros_like(rx)
    return [(zero, rz, -ry), (-rz, zero, rx), (ry, -rx, zero)]


def _rigid_face_transform(n, x_loaded, loaded, zero, x_ref, masters, ties=None):
    """T (n x n_reduced): DOFs in ``zero`` vanish, the loaded face's DOFs (3, m) at
    ``x_loaded`` (3, m) follow the kept ``masters`` (indices into U, Theta), put last; with
    ``ties`` = (slaves, P) the ``slaves`` are P times the tie's coarse values, the columns
    between the free DOFs and the masters. Returns T and the masters' first column."""
    loaded_all = loaded.ravel()
    if zero.size == 0 or loaded_all.size == 0:
        raise DesignInputError('the clamped or the loading face has no degrees of freedom')
    slaves, P = ties if ties is not None else (np.zeros(0, dtype=np.int64), None)
    free = np.setdiff1d(np.arange(n), np.concatenate([zero, loaded_all, slaves]))
    n_tie = 0 if P is None else P.shape[1]
    column = {m: free.size + n_tie + k for k, m in enumerate(masters)}
    rows, cols, vals = [free], [np.arange(free.size)], [np.ones(free.size)]
    if n_tie:
        Pc = P.tocoo()
        rows.append(slaves[Pc.row])
        cols.append(free.size + Pc.col)
        vals.append(Pc.data)
    r = x_loaded - np.asarray(x_ref, dtype=float)[:, None]
    for c in range(3):
        coefs = [(c, np.ones(r.shape[1]))] + [(3 + k, v) for k, v in enumerate(_skew_rows(r)[c])]
        for m, coef in coefs:
            if m in column and np.any(coef != 0):
                rows.append(loaded[c])
                cols.append(np.full(loaded[c].size, column[m]))
                vals.append(coef)
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, free.size + n_tie + len(masters)))
    return T, free.size + n_tie


# Symmetry classes of a quarter model (x >= 0, y >= 0; mirror planes x = 0 and y = 0): the loads
# (by master index, 0-5 = Fx, Fy, Fz, Mx, My, Mz) each class carries, and the displacement
# components held at zero on each plane (a field symmetric about x = 0 has u_x = 0 there, an
# antisymmetric one u_y = u_z = 0; likewise for y = 0).
SYMMETRY_CLASSES = {
    'SS': {'masters': (2,), 'zero_on_x0': (0,), 'zero_on_y0': (1,)},
    'AS': {'masters': (0, 4), 'zero_on_x0': (1, 2), 'zero_on_y0': (1,)},
    'SA': {'masters': (1, 3), 'zero_on_x0': (0,), 'zero_on_y0': (0, 2)},
    'AA': {'masters': (5,), 'zero_on_x0': (1, 2), 'zero_on_y0': (0, 2)},
}


@dataclass(frozen=True)
class Compliance:
    """A part's compliance at its loading face's reference point.

    Attributes
    ----------
    matrix : (m, m) array
        SI compliance; the first six rows/columns are (x, y, z, theta_x, theta_y, theta_z) at
        the reference point, any further one a load given as ``extra_loads``.
    n_dofs : int
        Degrees of freedom of the mesh (before the constraints).
    n_elements : int
    volume_m3 : float
    solve_s : float
        Wall time of assembly and solution [s].
    """

    matrix: np.ndarray
    n_dofs: int
    n_elements: int
    volume_m3: float
    solve_s: float


def seat_push_load(mesh, seat_facets, seat_area_m2):
    """Load vector of a unit push on each of two opposite seats (1 N each, uniform, outward).

    The traction on a seat is -n / A (n the solid's outward normal, A = ``seat_area_m2`` one
    whole seat's area), so the work-conjugate displacement ``f . u`` is the seats' separation
    increase [m per N]. On a quarter model the vector is the quarter's share.
    """
    fb = skfem.FacetBasis(mesh, SCALAR_ELEMENT(), facets=seat_facets, intorder=INTORDER)
    f = np.zeros(3 * fb.N)
    for c in range(3):
        f[c::3] = skfem.LinearForm(lambda v, w, c=c: -w.n[c] * v / seat_area_m2).assemble(fb)
    return f


def part_compliance(mesh, clamped_facets, loaded_facets, x_ref, material=STEEL,
                    extra_loads=(), quarter=False, interfaces=()):
    """Compliance of a part clamped on one face and loaded through a rigid face.

    Parameters
    ----------
    mesh : skfem.MeshHex
        The whole part, or with ``quarter`` its quarter x >= 0, y >= 0 (a part symmetric about
        both planes x = 0 and y = 0, its loading face and reference point on both).
    clamped_facets, loaded_facets : int arrays
        Facet indices of the clamped and of the (rigid) loading face.
    x_ref : (3,) array [m]
        Reference point of the rigid face (where loads act and motions are reported).
    material : Material
    extra_loads : sequence of (callable ``f(mesh) -> load vector``, class)
        Further work-conjugate loads on DOFs off both faces (e.g. :func:`seat_push_load`),
        each with its symmetry class ('SS', 'AS', 'SA' or 'AA', see ``SYMMETRY_CLASSES``; used
        with ``quarter`` only).
    quarter : bool
        Solve the quarter as four symmetry classes (four systems a quarter the size, two to
        three times faster than the whole) and assemble the whole part's compliance.
    interfaces : sequence of Interface
        Planes where pieces of ``mesh`` with different grids are tied (none: one conforming
        mesh).

    Returns
    -------
    Compliance
        ``n_dofs`` and ``n_elements`` are the mesh's (with ``quarter``, the quarter's);
        ``volume_m3`` is the whole part's.
    """
    t0 = time.perf_counter()
    basis = scalar_basis(mesh)
    K = stiffness_matrix(basis, material)
    n = K.shape[0]
    _, _, clamped = _vector_dofs(basis, clamped_facets)
    _, x_loaded, loaded = _vector_dofs(basis, loaded_facets)
    if np.intersect1d(clamped.ravel(), loaded.ravel()).size:
        raise DesignInputError('the clamped and the loading face share degrees of freedom')
    slaves, P, tie_x = _interface_ties(basis, interfaces)
    if np.intersect1d(slaves, np.concatenate([clamped.ravel(), loaded.ravel()])).size:
        raise DesignInputError('an interface shares degrees of freedom with the clamped or '
                               'the loading face')
    vectors = [make(mesh) for make, _ in extra_loads]
    m = 6 + len(vectors)
    if not quarter:
        cases = [(tuple(range(6)), clamped.ravel(), list(range(6, m)), 1.0,
                  np.ones(P.shape[1], dtype=bool))]
    else:
        cases = []
        x = basis.doflocs
        for name, cls in SYMMETRY_CLASSES.items():
            zero = [clamped.ravel()]
            tie_zero = np.zeros((3, tie_x.shape[1]), dtype=bool)  # (component, coarse node)
            for axis, key in ((0, 'zero_on_x0'), (1, 'zero_on_y0')):
                on_plane = np.nonzero(np.abs(x[axis]) < 1e-12)[0]
                zero += [3 * on_plane + c for c in cls[key]]
                for c in cls[key]:
                    tie_zero[c] |= np.abs(tie_x[axis]) < 1e-12
            # a slave on a mirror plane follows the coarse values there, themselves held
            zero = np.setdiff1d(np.concatenate(zero), np.concatenate([loaded.ravel(), slaves]))
            extra = [6 + j for j, (_, c) in enumerate(extra_loads) if c == name]
            cases.append((cls['masters'], zero, extra, 4.0, ~tie_zero.T.ravel()))
    C = np.zeros((m, m))
    for masters, zero, extra, scale, kept in cases:
        T, n_free = _rigid_face_transform(n, x_loaded, loaded, zero, x_ref, masters,
                                          ties=(slaves, P[:, kept]) if slaves.size else None)
        K_red = (T.T @ K @ T).tocsc()
        F = np.zeros((T.shape[1], len(masters) + len(extra)))
        F[n_free:, :len(masters)] = np.eye(len(masters)) / scale
        for k, j in enumerate(extra):
            F[:, len(masters) + k] = T.T @ vectors[j - 6]
        # K_red is symmetric positive definite: diagonal pivots are stable, and SuperLU's
        # symmetric mode keeps the ordering's fill (17 % less time than threshold pivoting)
        X = spla.splu(K_red, permc_spec='MMD_AT_PLUS_A', diag_pivot_thresh=0.0,
                      options={'SymmetricMode': True}).solve(F)
        index = np.array(list(masters) + extra)
        C[np.ix_(index, index)] = scale * (F.T @ X)
    volume = skfem.Functional(lambda w: 1.0 + 0.0 * w.x[0]).assemble(
        skfem.Basis(mesh, skfem.ElementHex1(), intorder=2))
    whole = 4 if quarter else 1
    return Compliance(matrix=C, n_dofs=n, n_elements=mesh.t.shape[1],
                      volume_m3=whole * float(volume), solve_s=time.perf_counter() - t0)


def solve_displacement(mesh, material, prescribed, interfaces=()):
    """Displacement with every boundary DOF prescribed (no body force): the patch test's solve.

    Parameters
    ----------
    mesh : skfem.MeshHex
    material : Material
    prescribed : callable ``g(x) -> (3, n) array``
        Displacement [m] at points x (3, n) [m], applied on all boundary DOFs (but those an
        interface ties, which follow their coarse values).
    interfaces : sequence of Interface
        Planes where pieces of ``mesh`` are tied (see :func:`part_compliance`).

    Returns
    -------
    basis : skfem.Basis
        The scalar basis; component c of the solution at scalar DOF i is ``u[3 i + c]``.
    u : array
        The solution at every vector DOF.
    """
    basis = scalar_basis(mesh)
    K = stiffness_matrix(basis, material)
    n = K.shape[0]
    slaves, P, tie_x = _interface_ties(basis, interfaces)
    i, x_b, boundary = _vector_dofs(basis, mesh.boundary_facets())
    x = np.zeros(3 * basis.N)
    x[boundary] = prescribed(x_b)
    kept = np.setdiff1d(np.arange(n), slaves)
    T = sp.identity(n, format='csr')[:, kept]
    if slaves.size:
        Pc = P.tocoo()
        T = sp.hstack([T, sp.csr_matrix((Pc.data, (slaves[Pc.row], Pc.col)),
                                        shape=(n, P.shape[1]))]).tocsr()
    q = np.zeros(T.shape[1])
    fixed = np.nonzero(np.isin(kept, np.setdiff1d(boundary.ravel(), slaves)))[0]
    q[fixed] = x[kept[fixed]]
    # the tie's coarse nodes on the outer boundary (the edges of its grid) are boundary DOFs
    edge = np.zeros(tie_x.shape[1], dtype=bool)
    offset = 0
    for face in interfaces:
        k = (len(face.x_nodes) * 2 - 1) * (len(face.y_nodes) * 2 - 1)
        loc = tie_x[:, offset:offset + k]
        edge[offset:offset + k] = (np.isclose(loc[0], face.x_nodes[0], rtol=0, atol=1e-12)
                                   | np.isclose(loc[0], face.x_nodes[-1], rtol=0, atol=1e-12)
                                   | np.isclose(loc[1], face.y_nodes[0], rtol=0, atol=1e-12)
                                   | np.isclose(loc[1], face.y_nodes[-1], rtol=0, atol=1e-12))
        offset += k
    on_edge = np.nonzero(np.repeat(edge, 3))[0]
    q[kept.size + on_edge] = prescribed(tie_x[:, edge]).T.ravel()
    fixed = np.concatenate([fixed, kept.size + on_edge])
    q = skfem.solve(*skfem.condense((T.T @ K @ T).tocsr(), np.zeros(T.shape[1]), x=q, D=fixed))
    return basis, T @ q

"""Parametric geometry and hexahedral meshes of the flexible mechanism's two parts (SI units).

The flexible mechanism (FM) of Shao et al. (2020, Section 3.3, Figs. 2(d), 3 and 5) is a rhombic
amplifier (RA) in series with a 2D flexure hinge (FH). Both are described here in one frame, the
FM frame: ``z`` along the FM from the baseboard to the stage, ``x`` along the PZT stack, ``y``
across (the RA's width ``br``). The paper fixes t1, lp, br, bf, l1 and l2 and varies tr, alpha_r
(RA) and lf, tf (FH); every other dimension is an assumption of this module, fixed before any
comparison with the paper's results, and listed with its reason in ``docs/design.md``.

RA: a rhombic frame around the PZT cavity, extruded by ``br`` along ``y``. Two end blocks (along
``x`` t1 thick, the stack's seats, lp apart) and two output blocks (``bf`` x ``bf`` in the x-z
profile) are joined by four straight legs of thickness tr (normal to their axis) inclined by
alpha_r to ``x``. Each leg leaves an end block's inner face just above the stack (z = hp/2) and
meets an output block's side face at its inner corner. The bottom output block's bottom face
(z = -height/2) is clamped; the top output block's top face, under the FH's bf x bf footprint, is
the loading face.

FH: two orthogonal leaf hinges in series, each lf long and tf thick, bf wide: the lower leaf is
thin in ``x`` (bends about ``y``), the upper one thin in ``y`` (bends about ``x``). Below, between
and above them sit bf x bf blocks of lengths l1, l2, l1; the bottom face (z = 0) is clamped, the
top face (z = length) is the loading face.

Meshes are hexahedral (skfem ``MeshHex``), with grid lines on every face of the solid so no
element straddles a boundary; sizes follow one rule (:class:`MeshDensity`) for all parts and for
the tests' closed-form cases.
"""

from dataclasses import dataclass
import math

import numpy as np
import skfem

from .errors import DesignInputError
from .fea import Interface

__all__ = [
    'GEOMETRY_VERSION', 'PAPER_FIXED', 'ASSUMED', 'STAGE_ASSUMED', 'TABLE1_LEVELS',
    'TABLE1_RANGES', 'TABLE2',
    'MeshDensity', 'CORNER_RATIO', 'SHIPPED_DENSITIES', 'MESH_LAYOUT', 'RhombicAmplifier',
    'FlexureHinge', 'box_mesh',
]

# Bumped whenever a dimension changes: the data files record it (and, in their provenance's
# ``mesh``, the MeshDensity they were made with).
GEOMETRY_VERSION = 2

# The ratio of successive corner layers (MeshDensity.corner_ratio), chosen by measurement
# (docs/design.md, "Mesh convergence").
CORNER_RATIO = 0.3

# The paper's fixed dimensions (Section 3.3), metres.
PAPER_FIXED = {
    't1_m': 3.0e-3,     # end-block (stack seat) thickness along the stack
    'lp_m': 17.98e-3,   # stack cavity length (18 mm stack, 20 um interference)
    'br_m': 10.5e-3,    # RA width (across, y)
    'bf_m': 5.0e-3,     # FH width
    'l1_m': 1.0e-3,     # FH end blocks (assumed meaning, docs/design.md)
    'l2_m': 2.0e-3,     # FH middle block (assumed meaning, docs/design.md)
}

# Dimensions the paper does not give, fixed before any comparison (reasons in docs/design.md).
ASSUMED = {
    'stack_height_m': 10.0e-3,  # the stack's 10 x 10 mm section: the seats span its height
    'output_block_length_m': 5.0e-3,  # = bf: the FH's bf x bf foot must sit on it
    'output_block_height_m': 5.0e-3,  # > the thickest leg's vertical cut (3 mm / cos 45 deg)
    'fillet_radius_m': 0.0,  # sharp corners everywhere (the compliance stays finite)
}

# The stage and its load, which the paper describes only in words (a thin square plate, a 970 g
# antenna): fixed here, before the next step's stage model is compared with anything (reasons in
# docs/design.md); the next step reports its results' sensitivity to each.
STAGE_ASSUMED = {
    'fm_arm_m': 20.0e-3,        # FM axes at +-l on x and y: RAs 24 mm long clear each other
    'plate_side_m': 50.0e-3,    # square plate covering the four FH feet (l + bf/2 + 2.5 mm)
    'plate_thickness_m': 5.0e-3,  # ten times the thinnest flexure: rigid next to them
    'antenna_mass_kg': 0.970,   # the paper's
    'antenna_radius_m': 50.0e-3,  # a uniform disc 100 mm across ...
    'antenna_height_m': 30.0e-3,  # ... its centre of mass 30 mm above the plate
}

# Table 1: five levels of each variable; ranges [min, max].
TABLE1_LEVELS = {
    'tr_m': (0.5e-3, 1.125e-3, 1.75e-3, 2.375e-3, 3.0e-3),
    'alpha_deg': (0.0, 11.25, 22.5, 33.75, 45.0),
    'lf_m': (0.5e-3, 1.125e-3, 1.75e-3, 2.375e-3, 3.0e-3),
    'tf_m': (0.5e-3, 1.125e-3, 1.75e-3, 2.375e-3, 3.0e-3),
}
TABLE1_RANGES = {name: (levels[0], levels[-1]) for name, levels in TABLE1_LEVELS.items()}

# Table 2: the optimum PSO found.
TABLE2 = {'tr_m': 1.16e-3, 'alpha_deg': 10.36, 'lf_m': 2.56e-3, 'tf_m': 0.5e-3}


def _check_range(name, value, lo, hi):
    if not (np.isfinite(value) and lo <= value <= hi):
        raise DesignInputError(f'{name} = {value!r} is outside [{lo}, {hi}] (Table 1)')


@dataclass(frozen=True)
class MeshDensity:
    """The one sizing rule of every mesh: element size, elements across thin features, and the
    geometric grading towards the re-entrant corners.

    Parameters
    ----------
    size_m : float > 0
        Target element edge [m]; a segment of length L gets ceil(L / size_m) elements.
    n_thin : int >= 1
        Minimum number of elements across a leg's or leaf's thickness (and along the
        cantilever's thickness in the tests).
    corner_layers : int >= 0
        Geometric layers towards every graded end (a re-entrant corner line, where a leg or a
        leaf meets a block): the element next to the corner, of about the through-thickness
        size e, is split at e r, e r^2, ..., e r^corner_layers from the corner, so the corner
        element is e r^corner_layers (Babuska & Guo's geometric mesh towards a singularity).
    corner_ratio : float in (0, 1)
        The ratio r of successive layers towards the corner.
    """

    size_m: float
    n_thin: int
    corner_layers: int = 0
    corner_ratio: float = CORNER_RATIO

    def __post_init__(self):
        if not (self.size_m > 0 and np.isfinite(self.size_m)):
            raise DesignInputError(f'MeshDensity.size_m = {self.size_m!r} must be > 0')
        if int(self.n_thin) != self.n_thin or self.n_thin < 1:
            raise DesignInputError(f'MeshDensity.n_thin = {self.n_thin!r} must be an int >= 1')
        if int(self.corner_layers) != self.corner_layers or self.corner_layers < 0:
            raise DesignInputError(
                f'MeshDensity.corner_layers = {self.corner_layers!r} must be an int >= 0')
        if not 0.0 < self.corner_ratio < 1.0:
            raise DesignInputError(
                f'MeshDensity.corner_ratio = {self.corner_ratio!r} must lie in (0, 1)')

    def divisions(self, length_m, thin=False):
        """Number of elements on a segment of ``length_m`` [m] (at least n_thin if ``thin``)."""
        n = max(1, math.ceil(length_m / self.size_m - 1e-9))
        return max(n, self.n_thin) if thin else n

    def spacing(self, length_m, end0_m=None, end1_m=None, minimum=1):
        """Node offsets [m] on a segment of ``length_m``, graded towards either end.

        Element sizes follow g(s) = min(size_m, e0 + GROWTH s, e1 + GROWTH (L - s)): about
        ``end0_m`` (``end1_m``) at the start (end), growing by GROWTH per unit distance (a
        grading of ratio ~1.5), never above ``size_m``; ungraded ends drop out. A graded end
        is a re-entrant corner line: its element is then split into ``corner_layers``
        geometric layers (:meth:`layered`).
        """
        s = np.linspace(0.0, length_m, 2001)
        g = np.full_like(s, self.size_m)
        if end0_m is not None:
            g = np.minimum(g, end0_m + GROWTH * s)
        if end1_m is not None:
            g = np.minimum(g, end1_m + GROWTH * (length_m - s))
        density = 1.0 / g
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(s))])
        n = max(minimum, math.ceil(cum[-1] - 1e-9))
        nodes = np.interp(np.linspace(0.0, cum[-1], n + 1), cum, s)
        return self.layered(nodes, start=end0_m is not None, end=end1_m is not None)

    def layered(self, nodes, start=False, end=False):
        """``nodes`` (increasing offsets [m]) with the first (``start``) and/or the last
        (``end``) element split geometrically towards its outer node: an element of size h
        gets nodes at h r^k, k = 1 ... corner_layers, from that end (r = corner_ratio)."""
        nodes = np.asarray(nodes, dtype=float)
        if self.corner_layers == 0:
            return nodes
        steps = self.corner_ratio ** np.arange(self.corner_layers, 0, -1)  # r^m ... r
        extra = []
        if start:
            extra.append(nodes[0] + (nodes[1] - nodes[0]) * steps)
        if end:
            extra.append(nodes[-1] - (nodes[-1] - nodes[-2]) * steps)
        return np.unique(np.concatenate([nodes] + extra))


# Element size growth per unit distance from a graded end (see MeshDensity.spacing).
GROWTH = 0.5

# The densities of the shipped data, per part: 1 mm elements, two across a leg or a leaf; the
# FH's leaves are graded by two geometric layers towards their root corners, the RA's legs are
# not (the RA's Table 2 convergence holds without). Their convergence is tabled in
# docs/design.md.
SHIPPED_DENSITIES = {
    'RA': MeshDensity(size_m=1.0e-3, n_thin=2),
    'FH': MeshDensity(size_m=1.0e-3, n_thin=2, corner_layers=2),
}

# How each part's mesh is laid out from its MeshDensity; bumped when that changes (the data
# files record it, so a file made with another layout is not compared with a fresh one). FH 2:
# two tensor pieces tied mid-way along l2, each graded across only where its leaf is; the corner
# grading starts from the element across the leaf (it started from tf / n_thin, capped by the
# element size, in layout 1).
MESH_LAYOUT = {'RA': 1, 'FH': 2}


def _grid(breaks, density, thin_segments=()):
    """Sorted grid coordinates through ``breaks``, each segment divided by ``density``."""
    breaks = np.asarray(breaks, dtype=float)
    pts = [breaks[:1]]
    for k in range(len(breaks) - 1):
        n = density.divisions(breaks[k + 1] - breaks[k], thin=k in thin_segments)
        pts.append(np.linspace(breaks[k], breaks[k + 1], n + 1)[1:])
    return np.concatenate(pts)


def _coarse_subset(nodes, size_m):
    """The sub-grid of ``nodes`` (increasing, from 0) with elements as long as possible up to
    ``size_m``: a grid of the same span whose every line is one of ``nodes``."""
    keep, i = [0], 0
    while i < len(nodes) - 1:
        j = int(np.searchsorted(nodes, nodes[i] + size_m * (1 + 1e-9), side='right')) - 1
        i = max(j, i + 1)
        keep.append(i)
    return np.asarray(nodes)[keep]


def _mirrored(half):
    """The grid of [-L, L] that is the mirror image of ``half`` (a grid of [0, L])."""
    return np.concatenate([-half[:0:-1], half])


def box_mesh(lengths_m, density, thin_axis=None, graded_axis=None):
    """A box [-lx/2, lx/2] x [-ly/2, ly/2] x [0, lz], meshed by the shared sizing rule.

    Parameters
    ----------
    lengths_m : (lx, ly, lz) [m]
        The box; x and y are centred on 0, z runs from 0 to lz (the clamped face is z = 0).
    density : MeshDensity
    thin_axis : int or None
        The axis (0, 1 or 2) that gets at least ``density.n_thin`` elements.
    graded_axis : int or None
        The axis whose two end faces meet the free surface in corner lines (a clamp, a rigid
        loading face): graded towards both ends from the thin axis's element size, with the
        density's corner layers, as a flexure's leaf is towards its blocks.

    Returns
    -------
    skfem.MeshHex
    """
    axes = []
    for axis, length in enumerate(lengths_m):
        start = 0.0 if axis == 2 else -length / 2
        if axis == graded_axis:
            if thin_axis is None:
                raise DesignInputError('box_mesh: graded_axis needs a thin_axis')
            e = lengths_m[thin_axis] / density.divisions(lengths_m[thin_axis], thin=True)
            axes.append(start + density.spacing(length, e, e))
        else:
            axes.append(_grid([start, start + length], density,
                              (0,) if thin_axis == axis else ()))
    return skfem.MeshHex.init_tensor(*axes)


@dataclass(frozen=True)
class FlexureHinge:
    """The 2D flexure hinge: two orthogonal leaves (lf x tf x bf) between bf x bf blocks.

    Parameters
    ----------
    lf_m : float
        Leaf length [m], Table 1 range [0.5, 3] mm.
    tf_m : float
        Leaf thickness [m], Table 1 range [0.5, 3] mm.
    """

    lf_m: float
    tf_m: float

    def __post_init__(self):
        _check_range('FH lf_m', self.lf_m, *TABLE1_RANGES['lf_m'])
        _check_range('FH tf_m', self.tf_m, *TABLE1_RANGES['tf_m'])

    @property
    def length_m(self):
        """Total length l_FH of Eq. 20 [m]: l1 + lf + l2 + lf + l1."""
        return 2 * PAPER_FIXED['l1_m'] + PAPER_FIXED['l2_m'] + 2 * self.lf_m

    def z_breaks(self):
        """The z coordinates [m] of the block/leaf interfaces, bottom to top."""
        l1, l2, lf = PAPER_FIXED['l1_m'], PAPER_FIXED['l2_m'], self.lf_m
        return np.cumsum([0.0, l1, lf, l2, lf, l1])

    def _grids(self, density, quarter):
        """The grid lines: across (graded towards a leaf's surfaces), its coarse subset, the
        z lines below and above the tie plane, and the tie plane z_m (mid-way along l2)."""
        bf, tf = PAPER_FIXED['bf_m'], self.tf_m
        n_core = max(math.ceil(density.n_thin / 2), density.divisions(tf / 2))
        e = tf / 2 / n_core  # the element across a leaf next to its root corners
        core = density.layered(np.linspace(0.0, tf / 2, n_core + 1), end=True)
        across = np.concatenate([core, tf / 2 + density.spacing(bf / 2 - tf / 2, e)[1:]])
        coarse = _coarse_subset(across, density.size_m)
        zb = self.z_breaks()
        z_m = 0.5 * (zb[2] + zb[3])
        segments = [(zb[0], zb[1], None, e), (zb[1], zb[2], e, e), (zb[2], z_m, e, None),
                    (z_m, zb[3], None, e), (zb[3], zb[4], e, e), (zb[4], zb[5], e, None)]
        z = [np.concatenate([[part[0][0]]] + [
            a + density.spacing(b - a, e0, e1,
                                minimum=density.n_thin if a in (zb[1], zb[3]) else 1)[1:]
            for a, b, e0, e1 in part]) for part in (segments[:3], segments[3:])]
        if not quarter:
            across, coarse = _mirrored(across), _mirrored(coarse)
        return across, coarse, z, z_m

    def mesh(self, density, quarter=False):
        """Hexahedral mesh of the FH: two tensor grids with the leaves' side cells removed,
        tied mid-way along the middle block (:meth:`interfaces`).

        The lower piece (the lower leaf, thin in x, and the blocks around it up to the tie) is
        graded across in x only, the upper piece in y only: a grid line runs through its whole
        piece, so each leaf's corner grading stays where that leaf's corners are. With
        ``quarter`` only x >= 0, y >= 0; the whole mesh is its mirror image in x = 0 and y = 0
        (n_thin counts elements across a leaf's whole thickness, ceil(n_thin / 2) on each side
        of its mid-plane).
        """
        tf = self.tf_m
        across, coarse, (z_low, z_up), _ = self._grids(density, quarter)
        zb = self.z_breaks()
        pieces = []
        for x, y, z, thin_axis, (z0, z1) in ((across, coarse, z_low, 0, zb[1:3]),
                                             (coarse, across, z_up, 1, zb[3:5])):
            piece = skfem.MeshHex.init_tensor(x, y, z)
            c = piece.p[:, piece.t].mean(axis=1)
            outside = (c[2] > z0) & (c[2] < z1) & (np.abs(c[thin_axis]) > tf / 2)
            pieces.append(piece.remove_elements(np.nonzero(outside)[0]))
        low, up = pieces
        return skfem.MeshHex(np.hstack([low.p, up.p]),
                             np.hstack([low.t, up.t + low.p.shape[1]]))

    def interfaces(self, density, quarter=False):
        """The tie of :meth:`mesh`'s two pieces (a one-element list of ``fea.Interface``): on
        the coarse grid both pieces share."""
        _, coarse, _, z_m = self._grids(density, quarter)
        return [Interface(z_m=float(z_m), x_nodes=tuple(coarse), y_nodes=tuple(coarse))]

    def clamped_facets(self, mesh):
        """Facets of the clamped bottom face z = 0."""
        return mesh.facets_satisfying(lambda x: np.isclose(x[2], 0.0, atol=1e-9),
                                     boundaries_only=True)

    def loading_facets(self, mesh):
        """Facets of the loading (top) face z = length."""
        top = self.length_m
        return mesh.facets_satisfying(lambda x: np.isclose(x[2], top, atol=1e-9),
                                     boundaries_only=True)

    def reference_point(self):
        """Centre of the loading face [m], where the 6 x 6 compliance is expressed."""
        return np.array([0.0, 0.0, self.length_m])


@dataclass(frozen=True)
class RhombicAmplifier:
    """The rhombic amplifier: end blocks, output blocks and four legs tr thick at alpha_r.

    Parameters
    ----------
    tr_m : float
        Leg thickness normal to its axis [m], Table 1 range [0.5, 3] mm.
    alpha_deg : float
        Leg angle to the stack axis x [deg], Table 1 range [0, 45].
    """

    tr_m: float
    alpha_deg: float

    def __post_init__(self):
        _check_range('RA tr_m', self.tr_m, *TABLE1_RANGES['tr_m'])
        _check_range('RA alpha_deg', self.alpha_deg, *TABLE1_RANGES['alpha_deg'])

    # Profile in the x-z plane, upper-right quarter; the rest by symmetry.
    def _dims(self):
        a = PAPER_FIXED['lp_m'] / 2                 # inner face of an end block
        t1 = PAPER_FIXED['t1_m']
        hs = ASSUMED['stack_height_m'] / 2          # leg's inner fibre leaves the block here
        b = ASSUMED['output_block_length_m'] / 2    # output block half length
        ho = ASSUMED['output_block_height_m']
        alpha = math.radians(self.alpha_deg)
        s = self.tr_m / math.cos(alpha)             # the leg's vertical cut
        zo = hs + (a - b) * math.tan(alpha)         # output block's inner face
        return a, t1, hs, b, ho, s, zo

    @property
    def height_m(self):
        """Total height along z [m] (bottom face to loading face)."""
        *_, ho, _, zo = self._dims()
        return 2 * (zo + ho)

    @property
    def leg_length_m(self):
        """Length of a leg along its axis [m] (between the blocks' faces)."""
        a, _, _, b, *_ = self._dims()
        return (a - b) / math.cos(math.radians(self.alpha_deg))

    def _quarter_blocks(self, density):
        """Quadrilateral blocks: corners counter-clockwise in x-z, node offsets in [0, 1] along
        the first (p00 -> p10) and the second (p00 -> p01) direction."""
        a, t1, hs, b, ho, s, zo = self._dims()
        ns = density.divisions(s, thin=True)
        e = s / ns  # element size at the legs' corners
        thick = np.linspace(0.0, 1.0, ns + 1)
        end_u = density.spacing(t1, e) / t1                  # graded towards the leg
        out_u = density.spacing(b, None, e) / b              # graded towards the leg
        seat_v = density.spacing(hs, None, e) / hs
        leg_u = density.spacing(self.leg_length_m, e, e) / self.leg_length_m
        top_v = density.spacing(ho - s, e) / (ho - s)
        return [
            # end block: seat part, then the part the leg joins
            ((a, 0.0), (a + t1, 0.0), (a + t1, hs), (a, hs), end_u, seat_v),
            ((a, hs), (a + t1, hs), (a + t1, hs + s), (a, hs + s), end_u, thick),
            # leg, from the output block's side face to the end block's inner face
            ((b, zo), (a, hs), (a, hs + s), (b, zo + s), leg_u, thick),
            # output block: the part the leg joins, then the rest
            ((0.0, zo), (b, zo), (b, zo + s), (0.0, zo + s), out_u, thick),
            ((0.0, zo + s), (b, zo + s), (b, zo + ho), (0.0, zo + ho), out_u, top_v),
        ]

    def profile(self, density, half=False):
        """The x-z profile as a quadrilateral mesh (with ``half``, only x >= 0).

        Returns
        -------
        points : (2, N) array [m]
            x and z of the profile's nodes.
        quads : (4, M) int array
            Node indices, counter-clockwise in the x-z plane.
        """
        pts, quads = [], []
        for (p00, p10, p11, p01, su, sv) in self._quarter_blocks(density):
            corners = np.array([p00, p10, p11, p01]).T
            nu, nv = len(su) - 1, len(sv) - 1
            u, v = np.meshgrid(su, sv, indexing='ij')
            w = np.stack([(1 - u) * (1 - v), u * (1 - v), u * v, (1 - u) * v])
            block = np.einsum('ck,kij->cij', corners, w).reshape(2, -1)
            idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
            q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]]).reshape(4, -1)
            for sx in ((1.0,) if half else (1.0, -1.0)):
                for sz in (1.0, -1.0):
                    mirrored = block * np.array([[sx], [sz]])
                    # a mirror image in one axis turns the quads clockwise: renumber them
                    qq = q if sx * sz > 0 else q[[1, 0, 3, 2]]
                    offset = sum(p.shape[1] for p in pts)
                    pts.append(mirrored)
                    quads.append(qq + offset)
        p = np.concatenate(pts, axis=1)
        t = np.concatenate(quads, axis=1)
        # merge the nodes blocks share (on a 1 nm lattice; features are >= 0.25 mm)
        keys = np.round(p / 1e-9).astype(np.int64)
        _, first, inverse = np.unique(keys.T, axis=0, return_index=True, return_inverse=True)
        return p[:, first], inverse.reshape(-1)[t]

    def mesh(self, density, quarter=False):
        """Hexahedral mesh: the profile extruded along y over the width br (with ``quarter``,
        only x >= 0, y >= 0; the whole mesh is its mirror image in x = 0 and y = 0)."""
        p2, q = self.profile(density, half=quarter)
        br, bf = PAPER_FIXED['br_m'], PAPER_FIXED['bf_m']
        y = _grid([0.0, bf / 2, br / 2], density)
        y = y if quarter else _mirrored(y)
        n2, ny = p2.shape[1], len(y)
        p = np.vstack([np.tile(p2[0], ny), np.repeat(y, n2), np.tile(p2[1], ny)])
        k = np.arange(ny - 1) * n2
        n00, n10, n11, n01 = (q[i][:, None] + k[None, :] for i in range(4))
        up = n2
        # skfem's MeshHex vertex order: offsets (x, y, z) = 000, 010, 100, 001, 110, 011, 101,
        # 111 (MeshHex.init_tensor); profile u ~ x, v ~ z, layers ~ y.
        t = np.stack([n00, n00 + up, n10, n01, n10 + up, n01 + up, n11, n11 + up])
        return skfem.MeshHex(p, t.reshape(8, -1).astype(np.int64))

    def clamped_facets(self, mesh):
        """Facets of the bottom output block's bottom face (z = -height/2)."""
        zb = -self.height_m / 2
        return mesh.facets_satisfying(lambda x: np.isclose(x[2], zb, atol=1e-9),
                                     boundaries_only=True)

    def loading_facets(self, mesh):
        """Facets of the top face under the FH's foot (|x|, |y| <= bf/2, z = height/2)."""
        zt, half = self.height_m / 2, PAPER_FIXED['bf_m'] / 2 + 1e-9
        return mesh.facets_satisfying(
            lambda x: np.isclose(x[2], zt, atol=1e-9) & (np.abs(x[1]) <= half),
            boundaries_only=True)

    def seat_facets(self, mesh):
        """Facets of the two stack seats (x = +-lp/2, |z| <= hp/2), where the stack pushes."""
        a, hs = PAPER_FIXED['lp_m'] / 2, ASSUMED['stack_height_m'] / 2 + 1e-9
        return mesh.facets_satisfying(
            lambda x: np.isclose(np.abs(x[0]), a, atol=1e-9) & (np.abs(x[2]) <= hs),
            boundaries_only=True)

    @property
    def seat_area_m2(self):
        """Area of one stack seat [m^2]: the stack's height times the RA's width."""
        return ASSUMED['stack_height_m'] * PAPER_FIXED['br_m']

    def reference_point(self):
        """Centre of the loading face [m]."""
        return np.array([0.0, 0.0, self.height_m / 2])

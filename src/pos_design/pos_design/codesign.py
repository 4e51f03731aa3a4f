"""The designs of the co-design study and their model files (issue 32, item 4).

From a structure to a controller: each design's tilt dynamics become a pair of stage-model
files (unloaded and loaded, :func:`pos_design.design.tilt_model_file`) that the plant and
MVSTC start from, and an index, ``designs.yaml``, lists every design with its dimensions, its
figures from the stage model and its files. ``pos_simulation.codesign`` runs the MVSTC circle
and a 200 µrad step on each through ``sweep`` and writes the table of ``docs/design.md``.

The designs: Table 2's, the Eq. 23 optimum, the stiffest and the widest-range corner of the
Eq. 23 box (of its 16 corners, the highest first natural frequency and the largest tilt
range) and a 3 x 3 grid over the rhombic amplifier's two variables (tr, αr at 25, 50 and 75 %
of their ranges) with the flexure hinge's (lf, tf) at the optimum's.
"""

import itertools
import os
from dataclasses import dataclass
from typing import List, Sequence

import numpy as np
import yaml

from .optimise import EQ23_BOUNDS, VARIABLES
from pos_stage_model.model_file import write_model_file

__all__ = ['CodesignDesign', 'codesign_designs', 'write_designs', 'INDEX', 'GRID_FRACTIONS']

INDEX = 'designs.yaml'
"""The index of the designs, beside their model files."""
GRID_FRACTIONS = (0.25, 0.5, 0.75)
"""Where the grid's (tr, αr) lie in their Eq. 23 ranges."""


@dataclass(frozen=True)
class CodesignDesign:
    """One design of the study: its name, what it is, its variables (tr_m, alpha_deg, lf_m,
    tf_m; SI and degrees) and its ``stage.StageResult``."""

    name: str
    role: str
    x: np.ndarray
    result: object

    def figures(self):
        """Tilt range [mrad], first, tilt and loaded tilt frequencies [Hz] of the model."""
        r = self.result
        return {'tilt_range_mrad': float(r.tilt_rad * 1e3),
                'first_frequency_hz': float(r.first_frequency_hz),
                'tilt_frequency_hz': float(r.tilt_mode().frequency_hz),
                'loaded_tilt_frequency_hz': float(r.tilt_mode(loaded=True).frequency_hz)}

    def file_name(self, loaded: bool) -> str:
        """The model file's name: ``<name>_unloaded.yaml`` or ``<name>_loaded.yaml``."""
        return f'{self.name}_{"loaded" if loaded else "unloaded"}.yaml'


def _corner_designs(model):
    corners = np.array(list(itertools.product(*(EQ23_BOUNDS[v] for v in VARIABLES))))
    tilt, frequency = model.evaluate(corners).T
    return corners[int(np.argmax(frequency))], corners[int(np.argmax(tilt))]


def codesign_designs(model, table2: Sequence[float], optimum: Sequence[float]
                     ) -> List[CodesignDesign]:
    """The study's designs (see the module's docstring) analysed by ``model``
    (``optimise.DesignModel``), in the table's order."""
    stiffest, widest = _corner_designs(model)
    named = [('table2', "the paper's Table 2", np.asarray(table2, float)),
             ('optimum', 'Eq. 23 optimum (PSO)', np.asarray(optimum, float)),
             ('stiffest', 'corner of the box with the highest first frequency', stiffest),
             ('widest', 'corner of the box with the widest tilt range', widest)]
    (tr_low, tr_high), (a_low, a_high) = EQ23_BOUNDS['tr_m'], EQ23_BOUNDS['alpha_deg']
    for i, f_tr in enumerate(GRID_FRACTIONS):
        for j, f_alpha in enumerate(GRID_FRACTIONS):
            x = np.array([tr_low + f_tr * (tr_high - tr_low),
                          a_low + f_alpha * (a_high - a_low), optimum[2], optimum[3]])
            named.append((f'grid_{i + 1}{j + 1}',
                          f'grid: tr at {100 * f_tr:g} %, αr at {100 * f_alpha:g} % of their '
                          "ranges, lf and tf the optimum's", x))
    return [CodesignDesign(name, role, x, model.analyse(x)) for name, role, x in named]


def write_designs(designs: Sequence[CodesignDesign], folder) -> List[str]:
    """Every design's two model files and the index ``designs.yaml`` into ``folder``; the
    paths written."""
    from .design import tilt_model_file     # design imports this module
    os.makedirs(folder, exist_ok=True)
    written, entries = [], []
    for design in designs:
        for loaded in (False, True):
            model = tilt_model_file(design.result, design.x, loaded,
                                    source={'design_name': design.name})
            written.append(str(write_model_file(os.path.join(folder, design.file_name(loaded)),
                                                model)))
        entries.append({'name': design.name, 'role': design.role,
                        **{name: float(value) for name, value in
                           zip(VARIABLES, design.x, strict=True)},
                        **design.figures(),
                        'unloaded_model': design.file_name(False),
                        'loaded_model': design.file_name(True)})
    path = os.path.join(folder, INDEX)
    header = ('# The co-design study\'s designs (python -m pos_design.design, make design): '
              'dimensions [m, deg],\n# figures of the stage model, model files beside this '
              'one. pos_simulation.codesign runs them.\n')
    tmp = path + '.tmp'
    with open(tmp, 'w') as f:
        f.write(header + yaml.safe_dump({'designs': entries}, sort_keys=False))
    os.replace(tmp, path)
    return written + [path]

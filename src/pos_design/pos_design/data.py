"""The shipped training and validation data: where they live, how they are read and compared.

Each part's file (``data/ra_compliance.yaml``, ``data/fh_compliance.yaml``) holds a
``provenance`` mapping (geometry version, mesh rule and sizes, element and quadrature, solver,
material, library versions, time), the ``training`` rows (Table 1's 5 x 5 points) and the
``validation`` rows (9 seeded interior points); a row is ``point`` (the part's two variables in
SI and degrees, named in ``variables``), ``compliance`` (SI, rows and columns named in
``dofs``) and the mesh's ``n_dofs``, ``n_elements`` and ``volume_m3``.
"""

import os

import numpy as np
import yaml

from .errors import DesignDataError

__all__ = ['data_dir', 'data_path', 'load', 'save', 'max_normalised_difference']

_FILES = {'RA': 'ra_compliance.yaml', 'FH': 'fh_compliance.yaml',
          'convergence': 'convergence.yaml'}


def data_dir():
    """The data folder: the source tree's ``data/`` or, installed, ``share/pos_design/data``."""
    here = os.path.dirname(os.path.abspath(__file__))
    source = os.path.join(os.path.dirname(here), 'data')
    if os.path.isdir(source):
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return os.path.join(get_package_share_directory('pos_design'), 'data')
    except (ImportError, LookupError) as exc:
        raise DesignDataError(
            f'no data folder beside {here} and no installed share: {exc}') from exc


def data_path(name, folder=None):
    """Path of the file ``name`` ('RA', 'FH' or 'convergence') in ``folder`` (default: shipped)."""
    if name not in _FILES:
        raise DesignDataError(f'data name = {name!r}; allowed: {", ".join(_FILES)}')
    return os.path.join(folder or data_dir(), _FILES[name])


def load(name, folder=None):
    """The mapping stored under ``name``; raises DesignDataError if a field is missing."""
    path = data_path(name, folder)
    if not os.path.isfile(path):
        raise DesignDataError(f'{path} does not exist (make design-data writes it)')
    with open(path) as f:
        content = yaml.safe_load(f)
    required = ('provenance',) + (('training', 'validation') if name != 'convergence' else ())
    for key in required:
        if key not in content:
            raise DesignDataError(f'{path} has no {key!r}')
    return content


def save(name, content, folder=None):
    """Write ``content`` under ``name`` atomically (a temporary file, then a rename)."""
    path = data_path(name, folder)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + '.tmp'
    with open(tmp, 'w') as f:
        yaml.safe_dump(content, f, sort_keys=False, width=100)
    os.replace(tmp, path)
    return path


def max_normalised_difference(a, b):
    """max |a_ij - b_ij| / sqrt(b_ii b_jj): entries zero by symmetry count on their row's and
    column's scale, not on their own round-off."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise DesignDataError(f'compliance shapes differ: {a.shape} and {b.shape}')
    d = np.sqrt(np.abs(np.diag(b)))
    return float(np.max(np.abs(a - b) / np.outer(d, d)))

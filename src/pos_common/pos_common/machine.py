"""What a run's numbers depend on besides its configuration: the machine, its libraries, the code.

The same configuration and seed give the same numbers bit for bit on one kind of machine
with the pinned wheels. Across CPUs they may part in the last bits: OpenBLAS picks its
kernels by CPU, numpy picks SIMD loops for exp/sin/… by CPU, and an adaptive loop near its
edge of stability amplifies a last-bit difference. Every recording stores this fingerprint
(the ``machine`` key of its experiment record), so that ``rerun`` can say whether two runs
are comparable bit for bit before it compares them. ROS-free.
"""

import ctypes
import hashlib
import importlib.util
import json
import platform
from importlib import metadata
from pathlib import Path
from typing import Dict

__all__ = ['machine_fingerprint', 'fingerprint_json', 'fingerprint_differences']


def _cpu_model() -> str:
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _openblas_core() -> str:
    """The kernel set OpenBLAS chose for this CPU (e.g. 'Haswell', 'SkylakeX', 'Zen')."""
    try:
        maps = Path('/proc/self/maps').read_text().splitlines()
    except OSError:
        return 'unknown'
    for path in sorted({line.split()[-1] for line in maps if 'openblas' in line.lower()}):
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ('scipy_openblas_get_corename64_', 'scipy_openblas_get_corename',
                     'openblas_get_corename64_', 'openblas_get_corename'):
            function = getattr(library, name, None)
            if function is not None:
                function.restype = ctypes.c_char_p
                return function().decode()
    return 'unknown'


def _version(distribution: str) -> str:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return 'not installed'


SUITE_PACKAGES = ('pos_stage_model', 'pos_common', 'pos_trajectory', 'pos_plant_sim',
                  'pos_controller', 'pos_recording', 'pos_analysis', 'pos_simulation',
                  'pos_realtime', 'pos_experiment')
"""The packages whose code computes a run's numbers or reads them."""


def suite_sources_hash() -> str:
    """SHA-256 (first 16 hex digits) of the installed suite's Python sources, file names and
    contents in a fixed order: another version of the code may give other numbers."""
    digest = hashlib.sha256()
    for package in SUITE_PACKAGES:
        spec = importlib.util.find_spec(package)
        if spec is None or not spec.submodule_search_locations:
            digest.update(f'{package}: not installed'.encode())
            continue
        directory = Path(list(spec.submodule_search_locations)[0])
        for path in sorted(directory.glob('*.py')):
            digest.update(f'{package}/{path.name}'.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def machine_fingerprint() -> Dict[str, str]:
    """CPU model and SIMD features numpy dispatches on, the OpenBLAS kernel set, the
    versions of Python, numpy (with its BLAS), scipy and numba (read from the installed
    distributions: the recorder does not import scipy or numba for this), and a hash of
    the suite's own sources."""
    import numpy
    from numpy._core._multiarray_umath import __cpu_features__
    blas = numpy.show_config(mode='dicts').get('Build Dependencies', {}).get('blas', {})
    dispatch = ('AVX512F', 'AVX512_SKX', 'AVX2', 'FMA3', 'AVX')
    return {
        'cpu': _cpu_model(),
        'cpu_features': ','.join(f for f in dispatch if __cpu_features__.get(f)),
        'blas': f"{blas.get('name', 'unknown')} {blas.get('version', '')}".strip(),
        'blas_core': _openblas_core(),
        'python': platform.python_version(),
        'numpy': numpy.__version__,
        'scipy': _version('scipy'),
        'numba': _version('numba'),
        'suite_sources': suite_sources_hash(),
    }


def fingerprint_json() -> str:
    """:func:`machine_fingerprint` as the JSON text a recording stores."""
    return json.dumps(machine_fingerprint(), sort_keys=True)


def fingerprint_differences(recorded: Dict[str, str], here: Dict[str, str]) -> Dict[str, tuple]:
    """{key: (recorded, here)} of every entry in which two fingerprints differ (a key one of
    them lacks counts, as 'unknown')."""
    return {key: (recorded.get(key, 'unknown'), here.get(key, 'unknown'))
            for key in sorted(set(recorded) | set(here))
            if recorded.get(key, 'unknown') != here.get(key, 'unknown')}

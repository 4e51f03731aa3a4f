"""The stage-model file: the four paths of a stage in Eq. 27's form, as ``identify`` writes
them and the plant, the controllers and the PID tuner read them.

::

    model:
      source: {bag: runs/chirp_open_loop-.../chirp_open_loop, experiment: chirp_open_loop,
               sha256: 3f2a...}
      stage: {antenna_mounted: false}
      paths:
        xx: {dc_gain_urad_per_v: 240.6, natural_frequency_hz: 710.0, damping_ratio: 0.0080,
             delay_s: 0.0, fit: {fit_percent: 96.5, residual_rms_urad: 0.70, samples: 40000},
             interval: {dc_gain_urad_per_v: [240.5, 240.6], ...}}
        xy: {...}
        yx: {...}
        yy: {...}

Each path is ``K ωn² / (s² + 2ζωn s + ωn²)`` from u [V] to tilt: K the DC gain [µrad/V as
Eq. 27 prints it], ωn = 2π fn, ζ the damping ratio; ``delay_s`` is the input's delay [s]
(whole samples and a fraction). ``fit`` and ``interval`` (95 %) are what the identification
measured; a hand-written file may leave them out. This module is the format's one home:
:func:`load_model_file` checks every entry and names the first one that is wrong.
"""

import hashlib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Mapping, Tuple

import yaml

from pos_stage_model.errors import StageModelError
from pos_stage_model.model import (EQ27_PATHS_URAD, PATHS, ContinuousStageModel,
                                   SecondOrderPath, eq27_model)
from pos_stage_model.units import URAD

__all__ = ['ModelPath', 'StageModelFile', 'load_model_file', 'write_model_file',
           'eq27_model_file', 'sha256_of', 'PATH_FIELDS', 'stage_model_file', 'nominal_stage',
           'model_key']

PATH_FIELDS = ('dc_gain_urad_per_v', 'natural_frequency_hz', 'damping_ratio', 'delay_s')
"""The parameters of a path, in the file's order and units."""


@dataclass(frozen=True)
class ModelPath:
    """One path: K [µrad/V], fn [Hz], ζ, delay [s]; what the fit measured (``fit``) and the
    95 % intervals (``interval``: field → (lo, hi)), if identified."""

    dc_gain_urad_per_v: float
    natural_frequency_hz: float
    damping_ratio: float
    delay_s: float = 0.0
    fit: Mapping[str, float] = field(default_factory=dict)
    interval: Mapping[str, Tuple[float, float]] = field(default_factory=dict)

    @classmethod
    def from_path(cls, path: SecondOrderPath, delay_s: float = 0.0) -> 'ModelPath':
        """A path of Eq. 27's form with its gain in µrad/(V·s²)."""
        return cls(path.dc_gain, path.natural_frequency_hz, path.damping_ratio, delay_s)

    def second_order_path(self, gain_scale: float = URAD) -> SecondOrderPath:
        """The path as :class:`~pos_stage_model.model.SecondOrderPath`, gain converted by
        ``gain_scale`` (default µrad → rad: rad/(V·s²))."""
        omega = 2 * math.pi * self.natural_frequency_hz
        return SecondOrderPath(self.dc_gain_urad_per_v * gain_scale * omega * omega,
                               2 * self.damping_ratio * omega, omega * omega)

    def as_dict(self) -> dict:
        entry = {name: float(getattr(self, name)) for name in PATH_FIELDS}
        if self.fit:
            entry['fit'] = {key: (int(value) if key == 'samples' else float(value))
                            for key, value in self.fit.items()}
        if self.interval:
            entry['interval'] = {key: [float(lo), float(hi)]
                                 for key, (lo, hi) in self.interval.items()}
        return entry


@dataclass(frozen=True)
class StageModelFile:
    """A stage model: its four paths, whether the antenna was mounted, where it came from."""

    paths: Mapping[str, ModelPath]
    antenna_mounted: bool = False
    source: Mapping[str, str] = field(default_factory=dict)

    def continuous_model(self, gain_scale: float = URAD) -> ContinuousStageModel:
        """The paths as the plant and the controllers take them, gains converted by
        ``gain_scale`` (default µrad → rad: rad/(V·s²); 1: µrad/(V·s²), as Eq. 27 prints)."""
        return ContinuousStageModel({name: self.paths[name].second_order_path(gain_scale)
                                     for name in PATHS})

    def delays_s(self) -> Dict[str, float]:
        return {name: self.paths[name].delay_s for name in PATHS}

    def as_dict(self) -> dict:
        return {'model': {'source': dict(self.source),
                          'stage': {'antenna_mounted': bool(self.antenna_mounted)},
                          'paths': {name: self.paths[name].as_dict() for name in PATHS}}}

    def to_text(self) -> str:
        return yaml.safe_dump(self.as_dict(), sort_keys=False, default_flow_style=None,
                              width=96)


def eq27_model_file() -> StageModelFile:
    """Eq. 27 as printed, as a model file (the default stage)."""
    return StageModelFile({name: ModelPath.from_path(path)
                           for name, path in EQ27_PATHS_URAD.items()},
                          source={'paper': 'Shao et al. 2020, Eq. 27'})


def sha256_of(paths) -> str:
    """The SHA-256 of the files ``paths`` read one after the other, in the order given."""
    digest = hashlib.sha256()
    for path in paths:
        with open(path, 'rb') as stream:
            for block in iter(lambda: stream.read(1 << 20), b''):
                digest.update(block)
    return digest.hexdigest()


_LIMITS = {
    'dc_gain_urad_per_v': (-1e6, 1e6, 'a number in [-1e6, 1e6] (µrad/V), not 0', True),
    'natural_frequency_hz': (0.1, 1e5, 'a number in [0.1, 1e5] Hz', False),
    'damping_ratio': (1e-5, 10.0, 'a number in [1e-5, 10]', False),
    'delay_s': (0.0, 1.0, 'a number in [0, 1] s', False),
}


def _number(where: str, value, name: str) -> float:
    low, high, allowed, nonzero = _LIMITS[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not low <= value <= high or (nonzero and value == 0):
        raise StageModelError(f'{where}.{name} = {value!r}: expected {allowed}')
    return float(value)


def _path(where: str, entry) -> ModelPath:
    if not isinstance(entry, dict):
        raise StageModelError(f'{where} = {entry!r}: expected a mapping of '
                              + ', '.join(PATH_FIELDS))
    unknown = sorted(set(entry) - set(PATH_FIELDS) - {'fit', 'interval'})
    if unknown:
        raise StageModelError(f'{where}.{unknown[0]}: unknown entry (allowed: '
                              + ', '.join(PATH_FIELDS + ('fit', 'interval')) + ')')
    values = {}
    for name in PATH_FIELDS:
        if name not in entry:
            if name == 'delay_s':
                continue
            raise StageModelError(f'{where}.{name}: missing')
        values[name] = _number(where, entry[name], name)
    fit = entry.get('fit') or {}
    interval = entry.get('interval') or {}
    if not isinstance(fit, dict) or not isinstance(interval, dict):
        raise StageModelError(f'{where}: fit and interval must be mappings')
    bounds = {}
    for name, pair in interval.items():
        if name not in PATH_FIELDS or not isinstance(pair, (list, tuple)) or len(pair) != 2 \
                or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in pair):
            raise StageModelError(f'{where}.interval.{name} = {pair!r}: expected [lo, hi] of '
                                  'one of ' + ', '.join(PATH_FIELDS))
        bounds[name] = (float(pair[0]), float(pair[1]))
    return ModelPath(**values, fit=dict(fit), interval=bounds)


def load_model_file(path) -> StageModelFile:
    """Read and check the model file at ``path``.

    Raises
    ------
    StageModelError
        The file is missing, not YAML, or an entry is missing or out of range (the message
        names the file and the entry).
    """
    where = f"model file '{path}'"
    try:
        document = yaml.safe_load(Path(path).read_text(encoding='utf-8'))
    except OSError as error:
        raise StageModelError(f'{where}: cannot read ({error.strerror})') from None
    except yaml.YAMLError as error:
        raise StageModelError(f'{where}: not valid YAML ({str(error).splitlines()[0]})') \
            from None
    model = document.get('model') if isinstance(document, dict) else None
    if not isinstance(model, dict):
        raise StageModelError(f'{where}: expected a mapping with a top-level key model')
    paths = model.get('paths')
    if not isinstance(paths, dict) or sorted(paths) != sorted(PATHS):
        found = sorted(paths) if isinstance(paths, dict) else paths
        raise StageModelError(f'{where}: model.paths = {found!r}: expected exactly '
                              + ', '.join(PATHS))
    stage = model.get('stage') or {}
    mounted = stage.get('antenna_mounted', False) if isinstance(stage, dict) else None
    if not isinstance(mounted, bool):
        raise StageModelError(f'{where}: model.stage.antenna_mounted = {mounted!r}: expected '
                              'true or false')
    source = model.get('source') or {}
    if not isinstance(source, dict):
        raise StageModelError(f'{where}: model.source = {source!r}: expected a mapping')
    return StageModelFile({name: _path(f'{where}: model.paths.{name}', paths[name])
                           for name in PATHS}, mounted,
                          {str(key): str(value) for key, value in source.items()})


def write_model_file(path, model: StageModelFile) -> Path:
    """Write ``model`` to ``path`` whole or not at all (a temporary file renamed over it)."""
    path = Path(path)
    temporary = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    try:
        temporary.write_text(model.to_text(), encoding='utf-8')
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()
    return path



def stage_model_file(path, antenna_mounted: bool, parameter: str) -> StageModelFile:
    """The model file at ``path`` (:func:`load_model_file`), checked to describe the
    unloaded stage (``antenna_mounted`` False) or the loaded one, as ``parameter`` (the name
    of the setting that gave it, for the message) takes it.

    Raises
    ------
    StageModelError
        The file is bad, or describes the other stage.
    """
    try:
        model = load_model_file(path)
    except StageModelError as error:
        raise StageModelError(f'{parameter}: {error}') from None
    if model.antenna_mounted != antenna_mounted:
        wanted = 'the loaded stage (antenna_mounted: true)' if antenna_mounted else \
            'the unloaded stage (antenna_mounted: false)'
        raise StageModelError(
            f"{parameter} = '{path}': model.stage.antenna_mounted = "
            f"{str(model.antenna_mounted).lower()}: {parameter} takes {wanted}")
    return model


def nominal_stage(model_file: str = '', gain_scale: float = URAD, antenna_mounted: bool = False,
                  parameter: str = 'model_file') -> ContinuousStageModel:
    """The stage a setting names: Eq. 27 as printed for ``''`` (:func:`~pos_stage_model.model.
    eq27_model`, the same numbers bit for bit as before model files), else the paths of the
    model file at ``model_file`` (:func:`stage_model_file`), gains converted by
    ``gain_scale`` (default µrad → rad). The file's delays are not part of it: the loop's
    delays are its parts' settings (the plant's ``drive_delay_s`` and
    ``sensor_delay_steps``, MVSTC's ``measurement_delay_steps``)."""
    if not model_file:
        return eq27_model(gain_scale)
    return stage_model_file(model_file, antenna_mounted, parameter).continuous_model(gain_scale)


def model_key(model: ContinuousStageModel) -> Tuple[Tuple[float, float, float], ...]:
    """The paths of ``model`` as a hashable tuple ((gain, a1, a0) in ``PATHS`` order), for a
    cache keyed by the stage."""
    return tuple((float(p.gain), float(p.a1), float(p.a0))
                 for p in (model.paths[name] for name in PATHS))

"""The trajectory node's parameters (ROS-free) and the shape they describe.

``PARAMETERS`` is what ``trajectory_node`` declares; :func:`shape_from_parameters` builds the
:mod:`~pos_trajectory.shapes` object and checks it against the stage's range. Amplitudes are
in µrad (the names say so); the shape works in rad.
"""

import math
from typing import Any, Dict

from pos_common.param_spec import ParamSpec, SpecTable
from pos_stage_model.units import URAD
from pos_trajectory.errors import TrajectoryConfigError
from pos_trajectory.shapes import (AXES, Chirp, CsvTrajectory, Ellipse, Hold, Shape, Sine,
                                   SmoothStart, Staircase, Step)

__all__ = ['PARAMETERS', 'SHAPES', 'shape_from_parameters', 'NODE_NAME']

NODE_NAME = 'trajectory'
SHAPES = ('circle', 'ellipse', 'hold', 'step', 'staircase', 'sine', 'chirp', 'csv')

PARAMETERS = SpecTable((
    ParamSpec('shape', 'circle', 'Reference shape', choices=SHAPES),
    ParamSpec('axis', 'x', "Axis of step, staircase, sine and chirp ('xy': chirp x then y)",
              choices=AXES),
    ParamSpec('amplitude_urad', 600.0,
              'Circle radius / ellipse, sine, step and chirp amplitude [urad]',
              -5000.0, 5000.0),
    ParamSpec('frequency_hz', 1.0, 'Circle / ellipse / sine frequency [Hz]', 1e-3, 1000.0),
    ParamSpec('phase_y_rad', math.pi / 5, 'Ellipse phase of y (Eq. 39: pi/5) [rad]',
              -2 * math.pi, 2 * math.pi),
    ParamSpec('hold_x_urad', 0.0, 'Hold: constant tilt about x [urad]', -5000.0, 5000.0),
    ParamSpec('hold_y_urad', 0.0, 'Hold: constant tilt about y [urad]', -5000.0, 5000.0),
    ParamSpec('step_time_s', 0.01, 'Step: time of the step [s]', 0.0, 1e6),
    ParamSpec('step_rise_s', 0.0,
              'Step: raised-cosine rise time (reference shaping); 0 = a jump [s]', 0.0, 10.0),
    ParamSpec('stair_step_urad', 15.0, 'Staircase: height of each stair [urad]',
              -1000.0, 1000.0),
    ParamSpec('stair_dwell_s', 0.1, 'Staircase: time on each stair [s]', 1e-4, 1e4),
    ParamSpec('stair_count', 8, 'Staircase: number of stairs after the first dwell at 0 [-]',
              1, 10_000),
    ParamSpec('chirp_start_hz', 10.0, 'Chirp: start frequency [Hz]', 1e-3, 5000.0),
    ParamSpec('chirp_end_hz', 1000.0, 'Chirp: end frequency [Hz]', 1e-3, 5000.0),
    ParamSpec('chirp_sweep_s', 2.0, 'Chirp: duration of the sweep [s]', 1e-3, 1e4),
    ParamSpec('chirp_segment_s', 2.5,
              'Chirp: sweep plus rest per axis; with axis xy, y starts here [s]', 1e-3, 1e4),
    ParamSpec('csv_file', '',
              'CSV: file with header time_s,theta_x_urad,theta_y_urad (or _rad); relative '
              'paths from the working directory'),
    ParamSpec('smooth_start_s', 0.0,
              'Raised-cosine fade-in of the shape over this time; 0 = off [s]', 0.0, 1e4),
    ParamSpec('chunk_steps', 1000, 'Samples per ReferenceChunk [steps]', 1, 1_000_000),
    ParamSpec('lookahead_steps', 5000, 'How far ahead of the plant to publish [steps]',
              1, 100_000_000),
    ParamSpec('plant_node', 'plant',
              "Node whose RUNNING statuses give the progress (relative: in this node's "
              'namespace)'),
    ParamSpec('start_timeout_s', 30.0, 'Wall time allowed for the start handshake [s]',
              0.1, 3600.0),
))


_SETTINGS = {
    'circle': ('amplitude_urad', 'frequency_hz'),
    'ellipse': ('amplitude_urad', 'frequency_hz', 'phase_y_rad'),
    'hold': ('hold_x_urad', 'hold_y_urad'),
    'step': ('axis', 'amplitude_urad', 'step_time_s', 'step_rise_s'),
    'staircase': ('axis', 'stair_step_urad', 'stair_count', 'stair_dwell_s'),
    'sine': ('axis', 'amplitude_urad', 'frequency_hz'),
    'chirp': ('axis', 'amplitude_urad', 'chirp_start_hz', 'chirp_end_hz', 'chirp_sweep_s',
              'chirp_segment_s'),
    'csv': ('csv_file',),
}
"""The parameters that define each shape, named in its errors."""


def _build(v: Dict[str, Any]) -> Shape:
    name = v['shape']
    amplitude = v['amplitude_urad'] * URAD
    if name in ('circle', 'ellipse', 'sine') and amplitude < 0:
        raise TrajectoryConfigError(f"amplitude_urad = {v['amplitude_urad']:g}: must be >= 0 "
                                    f'for {name}')
    if name != 'chirp' and v['axis'] == 'xy':
        raise TrajectoryConfigError("axis = 'xy': only for shape 'chirp'; use 'both'")
    if name == 'circle':
        return Ellipse(amplitude, amplitude, v['frequency_hz'], 0.0)
    if name == 'ellipse':
        return Ellipse(amplitude, amplitude, v['frequency_hz'], v['phase_y_rad'])
    if name == 'hold':
        return Hold(v['hold_x_urad'] * URAD, v['hold_y_urad'] * URAD)
    if name == 'step':
        return Step(v['axis'], amplitude, v['step_time_s'], v['step_rise_s'])
    if name == 'staircase':
        return Staircase(v['axis'], v['stair_step_urad'] * URAD, v['stair_dwell_s'],
                         v['stair_count'])
    if name == 'sine':
        return Sine(v['axis'], amplitude, v['frequency_hz'])
    if name == 'chirp':
        return Chirp(v['axis'], amplitude, v['chirp_start_hz'], v['chirp_end_hz'],
                     v['chirp_sweep_s'], v['chirp_segment_s'])
    if not v['csv_file']:
        raise TrajectoryConfigError("shape 'csv' needs csv_file")
    return CsvTrajectory(v['csv_file'])


def shape_from_parameters(values: Dict[str, Any]) -> Shape:
    """The shape the parameter values describe, checked against the stage's range.

    Raises
    ------
    TrajectoryConfigError
        One line naming the shape, the offending setting and what is allowed.
    """
    try:
        shape = _build(values)
        if values['smooth_start_s'] > 0:
            shape = SmoothStart(shape, values['smooth_start_s'])
        return shape.check_range()
    except TrajectoryConfigError as error:
        settings = ', '.join(f'{name} = {values[name]:g}' if isinstance(values[name], float)
                             else f'{name} = {values[name]!r}'
                             for name in _SETTINGS[values['shape']])
        raise TrajectoryConfigError(f"shape '{values['shape']}' ({settings}): {error}"
                                    ) from None

"""PNG plots of a run, drawn from its recording (matplotlib, no display needed).

:func:`write_plots` draws what fits the experiment's metrics: the trajectory with its
reference and the error against time (always); step responses; staircases; hysteresis
loops; the estimated frequency response of all four paths against Eq. 27; the control
signals; and, for MVSTC, the parameter estimates and the covariance trace.

Signals against time are drawn from their min/max envelopes (:mod:`pos_analysis.envelope`):
each column of 2^k steps is filled from its smallest to its largest value, so no sample
is left out however long the run, and the title says how many steps a column holds (1: the
samples themselves, drawn as a line). The trajectory (θy against θx) is drawn as the
square cells that at least one sample fell in (:class:`~pos_analysis.envelope.Raster`; the
panel's title gives the cell's side). Step responses and hysteresis loops, drawn only when
their whole-record metric was asked for, draw the samples.
"""

from pathlib import Path
from typing import List

import numpy as np

from pos_stage_model.response import eq27_discrete_response
from pos_stage_model.units import URAD
from pos_analysis.summary import RunSummary, RunTraces

__all__ = ['write_plots']


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _column(plt, rows: int, row_height_in: float):
    """A figure with ``rows`` panels one above the other, 8 in wide; (figure, panels)."""
    figure, axes = plt.subplots(rows, 1, squeeze=False, figsize=(8, row_height_in * rows),
                                layout='constrained')
    return figure, axes[:, 0]


def _save(plt, figure, path: Path) -> None:
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _rule(steps_per_column: int) -> str:
    """The decimation rule, as the plots' titles state it."""
    if steps_per_column == 1:
        return 'every sample'
    return f'min-max of each {steps_per_column} steps'


def draw_band(ax, t, low, high, scale: float = 1.0, **style):
    """One channel against time: a line through the samples (a column of one step) or the
    band from each column's min to its max; ``scale`` divides the values."""
    if len(t) and np.array_equal(low, high, equal_nan=True):
        return ax.plot(t, low / scale, **style)
    label = style.pop('label', None)
    color = style.pop('color', None)
    style.pop('lw', None)
    return ax.fill_between(t, low / scale, high / scale, step='post', lw=0.4,
                           color=color, edgecolor=color, label=label, **style)


def draw_cells(ax, raster, scale: float = 1.0, color='C0', label=None):
    """A path's marked cells (:class:`~pos_analysis.envelope.Raster`) in ``color``;
    ``scale`` divides the coordinates. Returns (the drawn cell's side [scaled units], a
    legend handle), (NaN, None) for an empty path."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    image, extent = raster.image()
    if image is None:
        return float('nan'), None
    ax.imshow(np.ma.masked_where(~image, image), origin='lower', interpolation='nearest',
              extent=[e / scale for e in extent], cmap=ListedColormap([color]), vmin=0,
              vmax=1, aspect='equal', alpha=0.8)
    return (extent[1] - extent[0]) / image.shape[1] / scale, Patch(color=color, label=label)


def _tracking(plt, traces: RunTraces, summary: RunSummary, path: Path) -> None:
    t, low, high = traces.channel('error_rad')
    rule = _rule(traces.signals.steps_per_column)
    figure = plt.figure(figsize=(11, 4.5), layout='constrained')
    grid = figure.add_gridspec(2, 2, width_ratios=(1, 1.6))
    xy = figure.add_subplot(grid[:, 0])
    _, reference = draw_cells(xy, traces.paths['reference_rad'], URAD, 'k', 'reference')
    cell, truth = draw_cells(xy, traces.paths['truth_rad'], URAD, 'C0', 'true tilt')
    xy.set(xlabel='θx [µrad]', ylabel='θy [µrad]',
           title=f'trajectory (cells of {cell:.3g} µrad a sample fell in)')
    xy.legend(handles=[h for h in (reference, truth) if h is not None], loc='upper right',
              fontsize=8)
    window = summary.window_s
    for row, axis in enumerate('xy'):
        ax = figure.add_subplot(grid[row, 1])
        draw_band(ax, t, low[:, row], high[:, row], URAD, lw=0.6, color='C0')
        ax.axvspan(window[0], window[1], color='0.9', zorder=0)
        stats = summary.errors[axis]
        ax.set(ylabel=f'e_{axis} [µrad]',
               title=f'θ{axis} error (true − reference): max {stats.max_abs_urad:.2f}, '
                     f'rms {stats.rms_urad:.2f} µrad in the shaded window')
        if stats.samples:
            span = stats.max_abs_urad
            ax.set_ylim(-1.5 * span - 1e-3, 1.5 * span + 1e-3)
    ax.set_xlabel('t [s]')
    figure.suptitle(f'errors drawn: {rule}', fontsize=8)
    _save(plt, figure, path)


def _steps(plt, traces: RunTraces, summary: RunSummary, path: Path) -> None:
    data = traces.data
    figure, axes = _column(plt, len(summary.step_metrics), 2.8)
    for ax, step in zip(axes, summary.step_metrics, strict=True):
        axis = 'xy'.index(step.axis)
        t = data.time_s - step.time_s
        near = (t >= -0.1 * max(step.settling_time_s, 0.01)) & (
            t <= 3 * max(np.nan_to_num(step.settling_time_s, nan=0.05), 0.005))
        ax.plot(t[near] * 1e3, data.reference_rad[near, axis] / URAD, 'k--', lw=1,
                label='reference')
        ax.plot(t[near] * 1e3, data.truth_rad[near, axis] / URAD, lw=1, label=f'θ{step.axis}')
        ax.plot(t[near] * 1e3, data.truth_rad[near, 1 - axis] / URAD, lw=0.8,
                label=f"θ{'yx'[axis]} (cross-axis)")
        ax.set(xlabel='time after the step [ms]', ylabel='tilt [µrad]',
               title=f'step {step.axis} {step.amplitude_urad:+.0f} µrad: settling '
                     f'{step.settling_time_s * 1e3:.1f} ms, overshoot '
                     f'{step.overshoot_percent:.1f} %')
        ax.legend(fontsize=8)
    _save(plt, figure, path)


def _staircase(plt, traces: RunTraces, summary: RunSummary, path: Path) -> None:
    figure, axes = _column(plt, len(summary.staircases), 3.0)
    rule = _rule(traces.signals.steps_per_column)
    for ax, stairs in zip(axes, summary.staircases, strict=True):
        axis = 'xy'.index(stairs.axis)
        for name, style in (('measured_rad', {'color': '0.6', 'lw': 0.4, 'label': 'measured'}),
                            ('truth_rad', {'color': 'C0', 'lw': 0.8, 'label': 'true tilt'}),
                            ('reference_rad', {'color': 'k', 'ls': '--', 'lw': 1,
                                               'label': 'reference'})):
            t, low, high = traces.channel(name)
            draw_band(ax, t, low[:, axis], high[:, axis], URAD, **style)
        ax.set(xlabel='t [s]', ylabel=f'θ{stairs.axis} [µrad]',
               title=f"staircase of {stairs.step_urad:g} µrad on {stairs.axis}: "
                     f"{'resolved' if stairs.resolved else 'NOT resolved'} ({rule})")
        ax.legend(fontsize=8)
    _save(plt, figure, path)


def _loops(plt, traces: RunTraces, summary: RunSummary, path: Path) -> None:
    data = traces.data
    figure, axes = plt.subplots(1, len(summary.loops), squeeze=False,
                                figsize=(5 * len(summary.loops), 4.5), layout='constrained')
    for ax, loop in zip(axes[0], summary.loops, strict=True):
        axis = 'xy'.index(loop.axis)
        ax.plot(data.u_v[:-1, axis], data.truth_rad[1:, axis] / URAD, lw=0.8)
        ax.set(xlabel=f'u_{loop.axis} [V]', ylabel=f'θ{loop.axis} [µrad]',
               title=f'open-loop cycle: width {loop.gap_urad:.0f} µrad, '
                     f'ratio {100 * loop.ratio:.1f} %')
        ax.grid(alpha=0.3)
    _save(plt, figure, path)


def _frequency_response(plt, summary: RunSummary, path: Path) -> None:
    paths = [p for p in ('xx', 'xy', 'yx', 'yy') if p in summary.responses]
    figure, axes = plt.subplots(2, len(paths), squeeze=False, sharex=True,
                                figsize=(3.6 * len(paths), 6), layout='constrained')
    ts = summary.sample_period_s
    for column, name in enumerate(paths):
        response = summary.responses[name]
        f = response.frequency_hz
        model = eq27_discrete_response(name, f, ts)
        magnitude, phase = axes[0, column], axes[1, column]
        magnitude.semilogx(f, 20 * np.log10(np.abs(response.response) / URAD), lw=0.8,
                           label='estimated (chirp)')
        magnitude.semilogx(f, 20 * np.log10(np.abs(model) / URAD), 'k--', lw=1,
                           label='Eq. 27 (ZOH)')
        phase.semilogx(f, np.degrees(np.unwrap(np.angle(response.response))), lw=0.8)
        phase.semilogx(f, np.degrees(np.unwrap(np.angle(model))), 'k--', lw=1)
        db, deg = summary.response_deviation[name]
        magnitude.set(title=f'G{name}: max {db:.2f} dB, {deg:.1f}°',
                      ylabel='|G| [dB re 1 µrad/V]')
        phase.set(xlabel='f [Hz]', ylabel='phase [deg]')
        magnitude.grid(alpha=0.3, which='both')
        phase.grid(alpha=0.3, which='both')
    axes[0, 0].legend(fontsize=8)
    _save(plt, figure, path)


def _control(plt, traces: RunTraces, path: Path) -> None:
    figure, axes = plt.subplots(2, 1, sharex=True, figsize=(9, 4.5), layout='constrained')
    t, low, high = traces.channel('u_v')
    for row, axis in enumerate('xy'):
        draw_band(axes[row], t, low[:, row], high[:, row], lw=0.6, color='C0')
        axes[row].set(ylabel=f'u_{axis} [V]', ylim=(-5.5, 5.5))
        axes[row].grid(alpha=0.3)
    axes[0].set_title(f'control signals (±5 V limits; '
                      f'{_rule(traces.signals.steps_per_column)})')
    axes[1].set_xlabel('t [s]')
    _save(plt, figure, path)


def _estimates(plt, traces: RunTraces, path: Path) -> None:
    names = traces.estimate_layout.split(',')
    t, low, high = traces.estimates.columns(traces.sample_period_s)
    rule = _rule(traces.estimates.steps_per_column)
    groups = (('G0, G1 (Y coefficients)', lambda n: ':y(' in n),
              ('B0 … (U coefficients) [µrad/V]', lambda n: ':u(' in n),
              ('c (constant) [µrad]', lambda n: n.endswith(':1')))
    figure, axes = plt.subplots(4, 1, sharex=True, figsize=(9, 9), layout='constrained')
    for ax, (title, pick) in zip(axes, groups, strict=False):
        for index, name in enumerate(names):
            if pick(name):
                draw_band(ax, t, low[:, index], high[:, index], lw=0.7, label=name,
                          color=f'C{index % 10}')
        ax.set(title=f'{title} ({rule} of the diagnostics)')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, ncol=4, loc='upper right')
    axes[3].set_yscale('log')
    draw_band(axes[3], t, np.maximum(low[:, -1], 1e-300), np.maximum(high[:, -1], 1e-300),
              lw=0.8, color='C0')
    axes[3].set(title='RLS covariance trace', xlabel='t [s]')
    axes[3].grid(alpha=0.3, which='both')
    _save(plt, figure, path)


def write_plots(traces: RunTraces, summary: RunSummary, directory) -> List[Path]:
    """Draw the run's plots into ``directory`` (created); return the files written."""
    plt = _pyplot()
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = [directory / 'tracking.png']
    _tracking(plt, traces, summary, written[-1])
    written.append(directory / 'control.png')
    _control(plt, traces, written[-1])
    if traces.estimates is not None:
        written.append(directory / 'estimates.png')
        _estimates(plt, traces, written[-1])
    if summary.step_metrics and traces.data is not None:
        written.append(directory / 'steps.png')
        _steps(plt, traces, summary, written[-1])
    if summary.staircases:
        written.append(directory / 'staircase.png')
        _staircase(plt, traces, summary, written[-1])
    if summary.loops and traces.data is not None:
        written.append(directory / 'hysteresis_loop.png')
        _loops(plt, traces, summary, written[-1])
    if summary.responses:
        written.append(directory / 'frequency_response.png')
        _frequency_response(plt, summary, written[-1])
    return written

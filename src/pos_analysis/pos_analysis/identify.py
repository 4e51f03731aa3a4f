"""``identify BAG --output FILE [--plots DIR]``: the stage's four paths from an open-loop
recording, as a stage-model file (:mod:`pos_stage_model.model_file`).

The recording must be open loop with drive on both inputs, one after the other (the shipped
``config/experiments/chirp_open_loop.yaml`` sweeps x, then y); the fit is
:func:`pos_analysis.identification.identify_paths`. ``--plots DIR`` draws the measured
frequency response of each path against the fitted one (magnitude and phase) and each
output's residual. Exit status 2, one line, nothing written, for a recording that cannot
identify the stage (closed loop, no drive, too short, not a recording).
"""

import argparse
import sys
from pathlib import Path
from typing import List, Optional

import numpy as np

from pos_analysis.errors import IdentificationError
from pos_analysis.signals import RecordingSignals, read_signals
from pos_common.errors import ConfigError
from pos_common.message_constants import SOURCE_OPEN_LOOP
from pos_recording.bag import BagReader
from pos_recording.errors import BagError
from pos_stage_model.model import PATHS
from pos_stage_model.model_file import (PATH_FIELDS, ModelPath, StageModelFile, sha256_of,
                                        write_model_file)
from pos_stage_model.units import URAD

__all__ = ['main', 'identify_recording', 'MIN_DURATION_S']

MIN_DURATION_S = 0.2
"""The shortest recording identify reads [s]: a few decay times of a 700 Hz mode at ζ 0.008
(each 28 ms) for each input."""
_SOURCE_NAMES = {0: 'open loop', 1: 'PID', 2: 'MVSTC'}


def identify_recording(bag, signals: Optional[RecordingSignals] = None) -> StageModelFile:
    """The stage model identified from the recording at ``bag`` (its ``signals`` if already
    read, :func:`~pos_analysis.signals.read_signals`).

    Raises
    ------
    IdentificationError
        The recording cannot identify the stage (the message says why).
    BagError
        Not a readable recording.
    """
    signals = read_signals(bag) if signals is None else signals
    command, measurement = signals.command, signals.measurement
    if len(command) == 0 or len(measurement) == 0:
        raise IdentificationError(f'{bag}: no drive commands or no measurements recorded')
    sources = np.unique(command['source'][:, 0]) if 'source' in command.columns else []
    closed = [int(s) for s in sources if int(s) != SOURCE_OPEN_LOOP]
    if closed:
        law = _SOURCE_NAMES.get(closed[0], closed[0])
        raise IdentificationError(
            f'{bag}: a closed-loop recording (drive from the {law} law, which is correlated '
            'with the sensor noise): identify needs an open-loop run (e.g. '
            'config/experiments/chirp_open_loop.yaml)')
    steps = min(len(command), len(measurement))
    if not (np.array_equal(command.steps[:steps], np.arange(steps))
            and np.array_equal(measurement.steps[:steps], np.arange(steps))):
        raise IdentificationError(f'{bag}: the recorded steps are not contiguous from 0 '
                                  '(a part of the recording is missing)')
    reader = BagReader(bag)
    ts = _sample_period_s(reader)
    if steps * ts < MIN_DURATION_S:
        raise IdentificationError(f'{bag}: {steps} steps ({steps * ts:g} s) recorded: too '
                                  f'short (at least {MIN_DURATION_S:g} s)')
    mounted = False
    truth = signals.truth
    if len(truth) and 'antenna_loaded' in truth.columns:
        loaded = truth['antenna_loaded'][:steps, 0]
        if np.any(loaded != loaded[0]):
            switch = int(np.flatnonzero(loaded != loaded[0])[0])
            raise IdentificationError(f'{bag}: the antenna is mounted at step {switch}, '
                                      'mid-recording: one stage at a time')
        mounted = bool(loaded[0])
    # The fit's modules (scipy.optimize, scipy.signal: seconds of imports on a loaded
    # machine) only once the recording has passed the checks above.
    from pos_analysis.identification import identify_paths
    paths = identify_paths(command['u'][:steps], measurement['measured'][:steps], ts)
    name = reader.experiment_section.get('name', '')
    source = {'bag': str(bag), 'experiment': str(name),
              'sha256': sha256_of(reader.files), 'steps': str(steps)}
    return StageModelFile(paths, mounted, source)


def _sample_period_s(reader: BagReader) -> float:
    """Ts [s] from the experiment stored with the recording (1e-4 if none)."""
    return float(reader.experiment_section.get('sample_period_s', 1e-4))


def format_model(model: StageModelFile) -> str:
    """The four paths with their 95 % intervals and fit, one line each."""
    lines = []
    for name in PATHS:
        path = model.paths[name]
        parts = []
        for key, unit in zip(PATH_FIELDS, ('urad/V', 'Hz', '', 's'), strict=True):
            value = getattr(path, key)
            low, high = path.interval.get(key, (value, value))
            parts.append(f'{key.split("_")[0]} {value:.6g} [{low:.6g}, {high:.6g}] {unit}'
                         .rstrip())
        fit = path.fit
        lines.append(f'G{name}  ' + ', '.join(parts)
                     + (f"; fit {fit['fit_percent']:.2f} %, residual "
                        f"{fit['residual_rms_urad']:.3f} urad rms" if fit else ''))
    return '\n'.join(lines)


def write_identification_plots(bag, model: StageModelFile, directory,
                               signals: Optional[RecordingSignals] = None) -> List[Path]:
    """bode.png (each path's measured response, the empirical transfer function, against
    the fitted one) and residuals.png (each output's measured minus fitted tilt), from the
    recording at ``bag`` (its ``signals`` if already read)."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot

    from pos_analysis.identification import path_response
    from pos_analysis.metrics import frequency_responses
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    signals = read_signals(bag) if signals is None else signals
    steps = min(len(signals.command), len(signals.measurement))
    u = signals.command['u'][:steps]
    y = signals.measurement['measured'][:steps]
    ts = _sample_period_s(BagReader(bag))
    measured = frequency_responses(u, y, ts, (1.0, 0.5 / ts))
    figure, axes = pyplot.subplots(2, 4, figsize=(16, 6), sharex=True)
    for column, name in enumerate(PATHS):
        f, response = _band_means(measured[name].frequency_hz, measured[name].response)
        smooth = np.geomspace(f[0], f[-1], 2000)
        fitted = _fitted_response(model.paths[name], smooth, ts)
        axes[0, column].loglog(f, np.abs(response) / URAD, '.', ms=3,
                               label='measured (DFT ratio, band means)')
        axes[0, column].loglog(smooth, np.abs(fitted) / URAD, '-', lw=1, label='fitted')
        axes[1, column].semilogx(f, np.degrees(np.angle(response)), '.', ms=3)
        axes[1, column].semilogx(smooth, np.degrees(np.angle(fitted)), '-', lw=1)
        axes[0, column].set_title(f'G{name}')
        axes[1, column].set_xlabel('frequency [Hz]')
    axes[0, 0].set_ylabel('|G| [urad/V]')
    axes[1, 0].set_ylabel('phase [deg]')
    axes[0, 0].legend(fontsize='small')
    figure.tight_layout()
    bode = directory / 'bode.png'
    figure.savefig(bode, dpi=110)
    pyplot.close(figure)
    figure, axes = pyplot.subplots(2, 1, figsize=(10, 5), sharex=True)
    time_s = np.arange(steps) * ts
    for out, axis in enumerate('xy'):
        fitted = sum(path_response(model.paths[axis + j].dc_gain_urad_per_v * URAD,
                                   model.paths[axis + j].natural_frequency_hz,
                                   model.paths[axis + j].damping_ratio,
                                   model.paths[axis + j].delay_s, u[:, i], ts)
                     for i, j in enumerate('xy'))
        residual = y[:, out] - fitted
        axes[out].plot(time_s, (residual - residual.mean()) / URAD, lw=0.3)
        axes[out].set_ylabel(f'theta_{axis} residual [urad]')
    axes[1].set_xlabel('t [s]')
    figure.tight_layout()
    residuals = directory / 'residuals.png'
    figure.savefig(residuals, dpi=110)
    pyplot.close(figure)
    return [bode, residuals]


def _band_means(frequency_hz: np.ndarray, response: np.ndarray, bands: int = 150):
    """The complex response averaged over ``bands`` log-spaced bands from 5 Hz (the DFT
    ratio of a sweep scatters from bin to bin with the noise; its band means show the path)."""
    edges = np.geomspace(5.0, frequency_hz.max() * (1 + 1e-9), bands + 1)
    index = np.digitize(frequency_hz, edges) - 1
    keep = (index >= 0) & (index < bands)
    count = np.bincount(index[keep], minlength=bands)
    mean = (np.bincount(index[keep], response[keep].real, bands)
            + 1j * np.bincount(index[keep], response[keep].imag, bands))
    frequency = np.bincount(index[keep], frequency_hz[keep], bands)
    filled = count > 0
    return frequency[filled] / count[filled], mean[filled] / count[filled]


def _fitted_response(path: ModelPath, frequency_hz: np.ndarray, ts: float) -> np.ndarray:
    """The fitted discrete path's response [rad/V] at ``frequency_hz`` (θ(k) from u(k − 1):
    the estimate's convention)."""
    from scipy.signal import freqz

    from pos_stage_model.model import delayed_path_coefficients
    b, a = delayed_path_coefficients(path.second_order_path(), ts, path.delay_s)
    _, response = freqz(np.concatenate([[0.0], b]), a, worN=2 * np.pi * frequency_hz * ts)
    return response


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='identify', description=__doc__.splitlines()[0])
    parser.add_argument('bag', help='bag directory or .mcap file of an open-loop run')
    parser.add_argument('--output', required=True, metavar='FILE',
                        help='the model file to write (YAML)')
    parser.add_argument('--plots', metavar='DIR', help='also draw bode.png and residuals.png')
    args = parser.parse_args(argv)
    try:
        signals = read_signals(args.bag)          # read once: the fit and the plots
        model = identify_recording(args.bag, signals)
    except (BagError, ConfigError) as error:
        print(f'identify: {error}', file=sys.stderr)
        return 2
    write_model_file(args.output, model)
    print(format_model(model))
    print(f'model file    {args.output}')
    if args.plots:
        for plot in write_identification_plots(args.bag, model, args.plots, signals):
            print(f'plot          {plot}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())


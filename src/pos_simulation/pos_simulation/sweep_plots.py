"""Pictures of a sweep's table (ROS-free): each metric against each swept number, with the
spread over seeds, and a heat map for a grid of two axes.

- ``<metric>_vs_<axis>.png``: the median over seeds with the band from the smallest to the
  largest, one line per value of the next axis that has at most eight (the other axes'
  values pooled; a log scale when the figures span more than two decades);
- ``<metric>_heatmap.png`` for a spec with two grid axes: the median over seeds of each
  cell (a log scale when the cells span more than two decades), with the worst case over
  seeds and the count of runs without figures (stopped safely, failed, lost) written in
  the cell.

Only the rows whose status is ``ok`` count (the others have no figures); a cell without one
is left blank.
"""

from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import numpy as np

__all__ = ['sweep_figures']

_MAX_LINES = 8


def _file_name(text: str) -> str:
    return ''.join(c if c.isalnum() or c in '-_' else '_' for c in text)


def _shown(value) -> str:
    return f'{value:.4g}' if isinstance(value, float) else str(value)


def _columns(table) -> Dict[str, np.ndarray]:
    return {name: np.asarray(table.column(name).to_pylist(), dtype=object)
            for name in table.column_names}


def _numbers(values: np.ndarray) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _spread(x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray,
                                                    np.ndarray]:
    """(x values, median, min, max of y at each)."""
    levels = np.unique(x)
    stats = []
    for level in levels:
        chosen = y[(x == level) & np.isfinite(y)]
        stats.append((np.median(chosen), chosen.min(), chosen.max()) if len(chosen)
                     else (np.nan,) * 3)
    stats = np.array(stats).reshape(-1, 3)
    return levels, stats[:, 0], stats[:, 1], stats[:, 2]


def sweep_figures(table, axes: Sequence[Tuple[str, str]], metrics: Sequence[str],
                  directory: Path, title: str = '') -> List[Path]:
    """Write the figures of ``table`` (a pyarrow table of :mod:`pos_simulation.sweep`) into
    ``directory``; their paths. ``axes``: (column, 'number' or 'label') of the swept axes."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    columns = _columns(table)
    ok = columns['status'] == 'ok'
    numeric = [name for name, kind in axes if kind == 'number']
    written = []
    for metric in metrics:
        y = np.where(ok, _numbers(columns[metric]), np.nan)
        for axis in numeric:
            x = _numbers(columns[axis])
            figure, plot = plt.subplots(figsize=(6.4, 4.0))
            others = [name for name, _ in axes if name != axis
                      and len(np.unique(columns[name])) <= _MAX_LINES]
            groups = ([(f'{others[0]} = {_shown(value)}', columns[others[0]] == value)
                       for value in np.unique(columns[others[0]])] if others
                      else [('', np.ones(len(x), dtype=bool))])
            for label, chosen in groups:
                levels, median, low, high = _spread(x[chosen], y[chosen])
                line, = plot.plot(levels, median, marker='o', label=label or 'median')
                plot.fill_between(levels, low, high, alpha=0.2, color=line.get_color())
            finite = y[np.isfinite(y)]
            if len(finite) and finite.min() > 0 and finite.max() / finite.min() > 100:
                plot.set_yscale('log')      # a stable region beside an unstable one
            plot.set_xlabel(axis)
            plot.set_ylabel(f'{metric}\n(median; band: min to max over seeds)', fontsize=9)
            plot.set_title(title)
            plot.grid(True, alpha=0.3)
            plot.legend(fontsize=8)
            figure.tight_layout()
            path = directory / f'{_file_name(metric)}_vs_{_file_name(axis)}.png'
            figure.savefig(path, dpi=100)
            plt.close(figure)
            written.append(path)
        grid_axes = [name for name, _ in axes]
        if len(grid_axes) == 2:
            written.append(_heatmap(plt, columns, grid_axes, metric, y, directory, title))
    return written


def _heatmap(plt, columns, grid_axes, metric, y, directory: Path, title: str) -> Path:
    from matplotlib.colors import LogNorm
    first, second = grid_axes
    rows, cols = np.unique(columns[first]), np.unique(columns[second])
    median = np.full((len(rows), len(cols)), np.nan)
    worst = np.full_like(median, np.nan)
    missing = np.zeros(median.shape, dtype=int)
    for i, a in enumerate(rows):
        for j, b in enumerate(cols):
            cell = (columns[first] == a) & (columns[second] == b)
            chosen = y[cell & np.isfinite(y)]
            missing[i, j] = int(np.sum(cell)) - len(chosen)
            if len(chosen):
                median[i, j], worst[i, j] = np.median(chosen), chosen.max()
    figure, plot = plt.subplots(figsize=(7.6, 5.8))
    finite = median[np.isfinite(median)]
    # A log scale when the cells span more than two decades (a stable corner beside an
    # unstable one), so that both can be read.
    norm = (LogNorm(finite.min(), finite.max()) if len(finite) and finite.min() > 0
            and finite.max() / finite.min() > 100 else None)
    image = plot.imshow(median, origin='lower', aspect='auto', cmap='viridis', norm=norm)
    plot.set_xticks(range(len(cols)), [_shown(v) for v in cols], rotation=45, fontsize=8)
    plot.set_yticks(range(len(rows)), [_shown(v) for v in rows], fontsize=8)
    for i in range(len(rows)):
        for j in range(len(cols)):
            text = f'{worst[i, j]:.3g}' if np.isfinite(worst[i, j]) else 'none'
            if missing[i, j]:
                text += f'\n{missing[i, j]} out'
            plot.text(j, i, text, ha='center', va='center', fontsize=6,
                      color='white' if np.isfinite(worst[i, j]) else 'black')
    plot.set_xlabel(second)
    plot.set_ylabel(first)
    plot.set_title((title + ': ' if title else '') + f'{metric}, median over seeds (cells: '
                   'worst; "out": stopped safely, failed or lost)', fontsize=8)
    figure.colorbar(image, ax=plot, label=metric)
    figure.tight_layout()
    path = directory / f'{_file_name(metric)}_heatmap.png'
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path

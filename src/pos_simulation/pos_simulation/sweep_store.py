"""The sweep's table on disk: Parquet part files per batch, consolidated, and a CSV (ROS-free).

Parquet cannot be appended to, so each batch's rows go to a part file of their own,
``DIR/parts/part-<first case>-<hash>.parquet``, written whole under a temporary name and
renamed (a part file is never half-written); a re-run reads them back and skips every case
whose key is there, unless it was ``lost``. At the end the rows of the spec's cases, in
case order, become ``DIR/results.parquet`` and ``DIR/results.csv`` (each written the same
way), the spec's own columns (axes, seed) taken from the spec as it is now.
"""

import hashlib
import os
from pathlib import Path
from typing import Any, Dict, Iterable, List

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from pos_simulation.sweep_spec import SweepSpec

__all__ = ['table_schema', 'write_part', 'finished_rows', 'consolidate', 'PARTS', 'RESULTS',
           'LOST']

PARTS = 'parts'
RESULTS = 'results'
LOST = 'lost'
"""A case whose worker died under it repeatedly (Dask's KilledWorker): re-run next time."""
_TYPES = {'float': pa.float64(), 'int': pa.int64(), 'bool': pa.bool_(), 'str': pa.string()}


def table_schema(spec: SweepSpec) -> pa.Schema:
    """The columns of ``spec``'s table: the case, its key, its axes, seed and whether it ran
    through the nodes, the metrics (µrad; ``settling_time_ms`` in ms), what happened, its
    configuration (JSON) and its wall time [s]."""
    fields = [('case', pa.int64()), ('key', pa.string()), ('experiment', pa.string())]
    fields += [(name, _TYPES[spec.column_types[name]]) for name, _ in spec.axes
               if name != 'experiment']
    if any('draw' in case.columns for case in spec.cases[:1]):
        fields.append(('draw', pa.int64()))
    fields += [('seed', pa.int64()), ('through_nodes', pa.bool_())]
    fields += [(metric.name, pa.float64()) for metric in spec.metrics]
    fields += [('status', pa.string()), ('error', pa.string()), ('stopped_at_s', pa.float64()),
               ('events', pa.string()), ('active', pa.string()),
               ('model_switches', pa.int64()), ('fallbacks', pa.int64()),
               ('config', pa.string()), ('wall_s', pa.float64())]
    return pa.schema(fields)


def _write_atomically(path: Path, write) -> None:
    temporary = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    try:
        write(temporary)
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


def write_part(directory: Path, rows: List[Dict[str, Any]], schema: pa.Schema) -> Path:
    """Write one batch's rows as a part file; its path."""
    parts = Path(directory) / PARTS
    parts.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(''.join(row['key'] for row in rows).encode()).hexdigest()[:12]
    path = parts / f'part-{min(row["case"] for row in rows):07d}-{digest}.parquet'
    table = pa.Table.from_pylist(rows, schema=schema)
    _write_atomically(path, lambda target: pq.write_table(table, target))
    return path


def finished_rows(directory: Path) -> Dict[str, Dict[str, Any]]:
    """{key: row} of every case in ``directory``'s part files that is not lost (a later part
    file's row wins: a lost case re-run)."""
    rows: Dict[str, Dict[str, Any]] = {}
    parts = Path(directory) / PARTS
    for path in sorted(parts.glob('part-*.parquet')) if parts.is_dir() else []:
        for row in pq.read_table(path).to_pylist():
            if row.get('status') != LOST or row['key'] not in rows:
                rows[row['key']] = row
    return rows


def consolidate(directory: Path, spec: SweepSpec, keys: Iterable[str],
                rows: Dict[str, Dict[str, Any]], schema: pa.Schema) -> pa.Table:
    """``results.parquet`` and ``results.csv`` of the spec's cases in order (``keys``: each
    case's key); the table."""
    ordered = []
    for case, key in zip(spec.cases, keys, strict=True):
        row = dict(rows[key])
        row.update(case.columns)
        row['case'] = case.index
        ordered.append(row)
    table = pa.Table.from_pylist(ordered, schema=schema)
    directory = Path(directory)
    _write_atomically(directory / f'{RESULTS}.parquet', lambda t: pq.write_table(table, t))
    _write_atomically(directory / f'{RESULTS}.csv', lambda t: pa_csv.write_csv(table, t))
    return table


def _cell(rows, metric: str) -> str:
    """'median (worst)' of the rows that ran ('ok'), and how many did not."""
    finite = sorted(r[metric] for r in rows if r['status'] == 'ok' and r[metric] == r[metric])
    out = len(rows) - len(finite)
    note = f'; {out} of {len(rows)} out' if out else ''
    if not finite:
        return 'none' + note
    middle = len(finite) // 2
    median = finite[middle] if len(finite) % 2 else (finite[middle - 1] + finite[middle]) / 2
    return f'{median:.3g} ({finite[-1]:.3g}){note}'


def summary_markdown(table: pa.Table, axes, metrics, title: str = '') -> str:
    """Markdown of ``table``: for each metric, the median over seeds and, in brackets, the
    worst case, of the rows whose status is ``ok``, by the swept axes (a grid of two axes
    as a matrix), with the count of the others ("out": stopped safely, diverged, failed or
    lost); and the count of each status."""
    rows = table.to_pylist()
    names = [name for name, _ in axes]
    statuses = {}
    for row in rows:
        statuses[row['status']] = statuses.get(row['status'], 0) + 1
    lines = [f'# {title}' if title else '# Sweep', '',
             f'{len(rows)} cases: ' + ', '.join(f'{count} {status}' for status, count
                                                in sorted(statuses.items())) + '.', '']
    for metric in metrics:
        lines += [f'## {metric}: median over seeds (worst)', '']
        if len(names) == 2:
            first, second = names
            columns = sorted({row[second] for row in rows})
            lines += [f'| {first} \\ {second} | ' + ' | '.join(f'{c:.4g}' if isinstance(c, float)
                                                             else str(c) for c in columns) + ' |',
                      '| --- |' + ' --- |' * len(columns)]
            for value in sorted({row[first] for row in rows}):
                cells = [_cell([r for r in rows if r[first] == value and r[second] == c],
                               metric) for c in columns]
                shown = f'{value:.4g}' if isinstance(value, float) else str(value)
                lines.append(f'| {shown} | ' + ' | '.join(cells) + ' |')
        else:
            lines += ['| ' + ' | '.join(names or ['all']) + ' | ' + metric + ' |',
                      '| --- |' * (len(names) or 1) + ' --- |']
            groups = sorted({tuple(row[n] for n in names) for row in rows}, key=repr)
            for group in groups:
                cells = [r for r in rows if tuple(r[n] for n in names) == group]
                lines.append('| ' + ' | '.join(map(str, group or ('all',))) + ' | '
                             + _cell(cells, metric) + ' |')
        lines.append('')
    return '\n'.join(lines)

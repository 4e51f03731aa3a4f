"""Per-step tables in step order, and the join of several at the steps they share (ROS-free).

A recording's rows come in receive order and in blocks; a :class:`Table` collects them and
hands them on sorted by step (:meth:`Table.take`, a :class:`Block` at a time, or the whole
table), and :class:`StepJoin` puts the blocks of several tables side by side at the steps
all of them have. :mod:`pos_analysis.signals` fills them from a recording.
"""

from dataclasses import dataclass
from typing import Dict, List, Mapping, Optional

import numpy as np

__all__ = ['BLOCK_ROWS', 'Block', 'Table', 'StepJoin']

BLOCK_ROWS = 8192
"""Rows per block of a streamed table (:func:`signal_blocks`), and how far behind the
newest step a table holds its rows back before it hands them on [steps]: a row that comes
later than that after its step was handed on is *late* (counted, not read)."""


@dataclass
class Block:
    """Rows of one table in step order: ``steps`` (n,) int64 and each column (n, width)
    float64 (SI, as :class:`RecordingSignals` names them)."""

    table: str
    steps: np.ndarray
    columns: Dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.steps)


class Table:
    """Columns of per-step values, filled block by block or row by row, read in step order.

    Each column is (N, width) float64. :meth:`take` hands on the rows up to a step, sorted
    by step (a recording is in receive order), the last of any repeated step kept;
    :meth:`finish` takes every row into :attr:`steps` and :attr:`columns` (the whole table
    in memory); a streamed reading (:func:`signal_blocks`) takes blocks instead, and
    counts in :attr:`late` the rows that came for a step already handed on.
    """

    def __init__(self, name: str = ''):
        self.name = name
        self._steps: List[np.ndarray] = []
        self._columns: Dict[str, List[np.ndarray]] = {}
        self.steps = np.zeros(0, dtype=np.int64)
        self.columns: Dict[str, np.ndarray] = {}
        self.pending = 0                   # rows added, not yet taken
        self.newest = -1                   # the largest step added [step]
        self.through = -1                  # every row up to this step was taken [step]
        self.late = 0                      # rows added for a step already taken

    def add_block(self, steps, **columns) -> None:
        """Rows for ``steps`` (n,); each column (n,) or (n × width,) flattened."""
        steps = np.asarray(steps, dtype=np.int64)
        if not len(steps):
            return
        self._steps.append(steps)
        for name, values in columns.items():
            values = np.asarray(values, dtype=np.float64)
            self._columns.setdefault(name, []).append(values.reshape(len(steps), -1))
        self.pending += len(steps)
        self.newest = max(self.newest, int(steps.max()))

    def add_row(self, step: int, **columns) -> None:
        self.add_block([step], **{name: np.atleast_1d(np.asarray(values, dtype=np.float64))
                                  for name, values in columns.items()})

    def take(self, through: Optional[int] = None) -> Block:
        """The rows added for steps up to ``through`` (None: all), in step order, the last
        of a repeated step kept; they leave the table. Rows for steps at or before an
        earlier ``take``'s are dropped and counted in :attr:`late`."""
        empty = Block(self.name, np.zeros(0, dtype=np.int64), {})
        if not self._steps:
            return empty
        steps = np.concatenate(self._steps) if len(self._steps) > 1 else self._steps[0]
        columns = {name: (np.concatenate(parts) if len(parts) > 1 else parts[0])
                   for name, parts in self._columns.items()}
        fresh = steps > self.through
        self.late += int(np.count_nonzero(~fresh))
        order = np.argsort(steps, kind='stable')
        order = order[fresh[order]]
        ready = len(order) if through is None else int(
            np.searchsorted(steps[order], through, side='right'))
        taken, kept = order[:ready], order[ready:]
        keep = np.ones(len(taken), dtype=bool)
        keep[:-1] = steps[taken][1:] != steps[taken][:-1]   # the last of a repeated step
        index = taken[keep]
        self._steps = [steps[kept]] if len(kept) else []
        self._columns = {name: [values[kept]] for name, values in columns.items()} if len(
            kept) else {}
        self.pending = len(kept)
        if not len(index):
            return empty
        self.through = max(self.through, int(steps[index[-1]]))
        return Block(self.name, steps[index], {name: values[index]
                                               for name, values in columns.items()})

    def finish(self) -> 'Table':
        """Every row into :attr:`steps` and :attr:`columns`."""
        block = self.take()
        if len(block):
            self.steps, self.columns = block.steps, block.columns
        return self

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.steps)


class StepJoin:
    """The rows of several tables at the steps all of them have, in step order, as the
    tables' blocks come (:func:`signal_blocks`).

    Parameters
    ----------
    columns : mapping
        Table name -> {column name in the table: name in the joined block}.

    A table's rows are held until every table has passed their step; memory is the lag
    between the tables (a block, and the reference's lookahead), except for a table that
    has no rows at all until the recording's end: the others' rows are held until then.
    """

    def __init__(self, columns: Mapping[str, Mapping[str, str]]):
        self.columns = {table: dict(names) for table, names in columns.items()}
        self._held: Dict[str, List[Block]] = {table: [] for table in self.columns}
        self._through = {table: -1 for table in self.columns}
        self._joined = -1                   # rows up to this step were joined [step]
        self.rows = {table: 0 for table in self.columns}
        """Rows each table brought (joined or not)."""

    def add(self, block: Block) -> Optional[Block]:
        """Take ``block`` in; the joined rows it completes (None if none)."""
        names = self.columns.get(block.table)
        if names is None or not len(block):
            return None
        self.rows[block.table] += len(block)
        self._held[block.table].append(Block(block.table, block.steps,
                                             {name: block[name] for name in names}))
        self._through[block.table] = int(block.steps[-1])
        return self._join(min(self._through.values()))

    def finish(self) -> Optional[Block]:
        """The joined rows still held (at the recording's end)."""
        return self._join(None)

    def _join(self, through: Optional[int]) -> Optional[Block]:
        if through is not None:
            if through <= self._joined:
                return None                  # no table passed a new step
            self._joined = through
        ready = {}
        for table, blocks in self._held.items():
            # A table's blocks come in step order: those up to ``through`` are ready, the
            # first beyond it is cut, the rest stay as they are (not copied again).
            taken, kept = [], []
            for index, block in enumerate(blocks):
                if through is None or block.steps[-1] <= through:
                    taken.append(block)
                    continue
                cut = int(np.searchsorted(block.steps, through, side='right'))
                if cut:
                    taken.append(Block(table, block.steps[:cut],
                                       {n: v[:cut] for n, v in block.columns.items()}))
                kept = [Block(table, block.steps[cut:],
                              {n: v[cut:] for n, v in block.columns.items()}),
                        *blocks[index + 1:]]
                break
            self._held[table] = kept
            if not taken:                    # none ready: none of its rows is still to come
                ready[table] = (np.zeros(0, dtype=np.int64), {})
                continue
            ready[table] = (np.concatenate([b.steps for b in taken]),
                            {name: np.concatenate([b[name] for b in taken])
                             for name in self.columns[table]})
        common = None
        for steps, _ in ready.values():
            common = steps if common is None else np.intersect1d(common, steps,
                                                                 assume_unique=True)
        if common is None or not len(common):
            return None
        joined = {}
        for table, (steps, columns) in ready.items():
            if not len(steps):
                continue
            _, index, _ = np.intersect1d(steps, common, assume_unique=True,
                                         return_indices=True)
            for name, values in columns.items():
                joined[self.columns[table][name]] = values[index]
        return Block('joined', common, joined)

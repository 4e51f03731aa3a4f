"""Generated sections of a docs page, between two marker lines (``make bench``, ``make
design``): a table a tool produces is written into its page by the tool, so it cannot drift."""

import os
from pathlib import Path

__all__ = ['replace_between_markers', 'replace_marked_block', 'check_marked_page']


def replace_between_markers(text: str, content: str, begin: str, end: str,
                            where: str = 'the page') -> str:
    """``text`` with what lies between the lines ``begin`` and ``end`` replaced by
    ``content``; the markers and everything outside them are kept as they are.

    Raises ValueError naming ``where`` and the marker when a marker is missing, appears more
    than once, or ``end`` comes before ``begin``: a page without its markers is never
    rewritten, nor appended to.
    """
    lines = text.splitlines(keepends=True)
    found = {}
    for marker in (begin, end):
        indices = [i for i, line in enumerate(lines) if line.strip() == marker]
        if len(indices) != 1:
            problem = 'has no line' if not indices else f'has {len(indices)} lines'
            raise ValueError(f'{where} {problem} {marker!r}: expected exactly one, on a line '
                             'of its own')
        found[marker] = indices[0]
    if found[end] < found[begin]:
        raise ValueError(f'{where}: {end!r} comes before {begin!r}')
    body = content if content.endswith('\n') or not content else content + '\n'
    return ''.join(lines[:found[begin] + 1]) + body + ''.join(lines[found[end]:])


def replace_marked_block(path, content: str, begin: str, end: str) -> None:
    """:func:`replace_between_markers` on the file at ``path``, written whole under a
    temporary name and renamed (never half-written)."""
    path = Path(path)
    text = replace_between_markers(path.read_text(encoding='utf-8'), content, begin, end,
                                   where=str(path))
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(text, encoding='utf-8')
    os.replace(tmp, path)


def check_marked_page(path, begin: str, end: str) -> None:
    """Raise what :func:`replace_marked_block` would (OSError, or ValueError naming the page
    and the marker), before the work that makes the section is done."""
    path = Path(path)
    replace_between_markers(path.read_text(encoding='utf-8'), '', begin, end, where=str(path))

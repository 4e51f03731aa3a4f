"""make design's writing of docs/design.md: its sections replace the text between their
markers and nothing else, so a second run leaves the page as the first did."""

import pytest

from pos_common.doc_markers import replace_marked_block
from pos_design.design_report import BEGIN, END, _wrap


def test_block_between_markers_is_replaced_and_the_rest_kept(tmp_path):
    page = tmp_path / 'design.md'
    page.write_text(f'# Title\n\nhand-written text\n\n{BEGIN}\n{END}\n\nafter the block\n')
    replace_marked_block(page, 'first\n', BEGIN, END)
    once = page.read_text()
    assert once == f'# Title\n\nhand-written text\n\n{BEGIN}\nfirst\n{END}\n\nafter the block\n'
    replace_marked_block(page, 'second\n', BEGIN, END)
    text = page.read_text()
    assert 'first' not in text and 'second' in text
    assert text.count(BEGIN) == 1 and text.endswith('after the block\n')
    replace_marked_block(page, 'second\n', BEGIN, END)
    assert page.read_text() == text


def test_if_the_page_lacks_its_markers_then_it_is_left_as_it_was(tmp_path):
    page = tmp_path / 'design.md'
    page.write_text('# Title\n\nhand-written text\n')
    with pytest.raises(ValueError, match='has no line'):
        replace_marked_block(page, 'table\n', BEGIN, END)
    assert page.read_text() == '# Title\n\nhand-written text\n'
    assert list(tmp_path.iterdir()) == [page]


def test_wrap_keeps_tables_and_code():
    long = 'word ' * 40
    text = _wrap(f'{long}\n| a | {long} |\n```\n{long}\n```\n- {long}')
    lines = text.split('\n')
    assert all(len(line) <= 96 for line in lines if not line.startswith(('|', 'word')))
    assert f'| a | {long} |' in lines and long in lines
    assert any(line.startswith('  word') for line in lines)

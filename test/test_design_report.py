"""make design's writing of docs/design.md: its sections replace the text between their
markers and nothing else, so a second run leaves the page as the first did."""

from pos_design.design_report import BEGIN, END, _replace_block, _wrap


def test_block_between_markers_is_replaced_and_the_rest_kept(tmp_path):
    page = tmp_path / 'design.md'
    page.write_text('# Title\n\nhand-written text\n')
    _replace_block(str(page), BEGIN, END, 'first\n')
    once = page.read_text()
    assert once.startswith('# Title\n\nhand-written text\n\n' + BEGIN)
    assert once.rstrip().endswith(END)
    page.write_text(once + '\nafter the block\n')
    _replace_block(str(page), BEGIN, END, 'second\n')
    text = page.read_text()
    assert 'first' not in text and 'second' in text
    assert text.count(BEGIN) == 1 and text.endswith('after the block\n')
    _replace_block(str(page), BEGIN, END, 'second\n')
    assert page.read_text() == text


def test_wrap_keeps_tables_and_code():
    long = 'word ' * 40
    text = _wrap(f'{long}\n| a | {long} |\n```\n{long}\n```\n- {long}')
    lines = text.split('\n')
    assert all(len(line) <= 96 for line in lines if not line.startswith(('|', 'word')))
    assert f'| a | {long} |' in lines and long in lines
    assert any(line.startswith('  word') for line in lines)

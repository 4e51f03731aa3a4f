"""Generated tables in the docs: ``make bench`` writes its table between two marker lines of
docs/performance.md and leaves the rest of the page alone (ROS-free, no measuring)."""

import importlib.util

import pytest

from harness import ROOT

_SPEC = importlib.util.spec_from_file_location('bench', ROOT / 'tools' / 'bench.py')
bench = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(bench)

BEGIN, END = bench.BEGIN_MARKER, bench.END_MARKER
PAGE = ('# Performance\n\nprose before\n\n' + BEGIN + '\nold table\nold line 2\n' + END
        + '\n\nprose after, with `make bench` in it\n')


def test_if_the_markers_are_there_then_only_the_text_between_them_is_replaced():
    new = bench.replace_between_markers(PAGE, '| a | b |\n| --- | --- |\n')
    assert new == ('# Performance\n\nprose before\n\n' + BEGIN + '\n| a | b |\n| --- | --- |\n'
                   + END + '\n\nprose after, with `make bench` in it\n')


def test_if_replaced_twice_then_the_page_is_what_one_replacement_gives():
    once = bench.replace_between_markers(PAGE, 'table 1')
    twice = bench.replace_between_markers(bench.replace_between_markers(PAGE, 'table 0'),
                                          'table 1')
    assert once == twice
    assert once.count(BEGIN) == once.count(END) == 1
    assert 'old table' not in once and 'table 1\n' + END in once


def test_if_the_content_is_empty_then_the_markers_close_up_and_the_rest_is_kept():
    new = bench.replace_between_markers(PAGE, '')
    assert BEGIN + '\n' + END + '\n' in new
    assert new.startswith('# Performance\n\nprose before\n\n')
    assert new.endswith('\n\nprose after, with `make bench` in it\n')


@pytest.mark.parametrize('page, problem', [
    (PAGE.replace(BEGIN + '\n', ''), 'has no line'),
    (PAGE.replace(END + '\n', ''), 'has no line'),
    ('# Performance\n\nno markers at all\n', 'has no line'),
    (PAGE + BEGIN + '\n', 'has 2 lines'),
    ('a\n' + END + '\nb\n' + BEGIN + '\nc\n', 'comes before'),
    (PAGE.replace(BEGIN + '\n', 'text ' + BEGIN + '\n'), 'has no line'),   # not on its own
])
def test_if_a_marker_is_missing_repeated_or_misplaced_then_a_clear_error(page, problem):
    with pytest.raises(ValueError, match=problem) as error:
        bench.replace_between_markers(page, 'table', where='docs/performance.md')
    assert str(error.value).startswith('docs/performance.md')


def test_if_the_page_is_written_then_only_the_block_changes(tmp_path):
    page = tmp_path / 'performance.md'
    page.write_text(PAGE, encoding='utf-8')
    bench.write_page(page, 'new table\n')
    assert page.read_text(encoding='utf-8') == PAGE.replace('old table\nold line 2\n',
                                                            'new table\n')
    assert [p.name for p in tmp_path.iterdir()] == ['performance.md']


def test_if_the_page_has_no_markers_then_writing_it_leaves_it_as_it_was(tmp_path):
    page = tmp_path / 'performance.md'
    page.write_text('# Performance\n', encoding='utf-8')
    with pytest.raises(ValueError, match='has no line'):
        bench.write_page(page, 'new table\n')
    assert page.read_text(encoding='utf-8') == '# Performance\n'
    assert [p.name for p in tmp_path.iterdir()] == ['performance.md']


def test_the_shipped_performance_page_has_its_markers_once_each():
    text = (ROOT / 'docs' / 'performance.md').read_text(encoding='utf-8')
    assert bench.replace_between_markers(text, 'x').count(BEGIN) == 1

"""The controller's reference buffer: chunks out of order, overlapping, gaps (ROS-free)."""

import numpy as np
import pytest

from pos_controller.reference_buffer import ReferenceBuffer


def _chunk(start, count, offset=0.0):
    """Setpoints whose value names their step: x = step (+ offset), y = −step [rad]."""
    steps = np.arange(start, start + count, dtype=float)
    return start, steps + offset, -steps


def test_if_chunks_arrive_out_of_order_then_every_step_is_answered_once_it_is_covered():
    buffer = ReferenceBuffer()
    buffer.add(*_chunk(100, 100))
    assert buffer.get(50) is None                 # not covered yet: the controller waits
    assert buffer.get(150) == (150.0, -150.0)
    buffer.add(*_chunk(0, 100))
    assert buffer.get(0) == (0.0, -0.0)
    assert buffer.get(99) == (99.0, -99.0)
    assert buffer.get(100) == (100.0, -100.0)
    assert buffer.get(200) is None                # past the last chunk


def test_if_chunks_overlap_then_the_earlier_chunk_answers_until_a_later_step_is_asked():
    """Overlap (a re-sent chunk): a step both cover is answered by the chunk that starts
    first; looking up a step only the later chunk covers forgets the earlier one."""
    buffer = ReferenceBuffer()
    buffer.add(*_chunk(0, 100))
    buffer.add(*_chunk(50, 100, offset=0.5))
    assert buffer.get(60) == (60.0, -60.0)
    assert buffer.get(120) == (120.5, -120.0)
    assert buffer.get(60) == (60.5, -60.0)        # the first chunk is gone
    assert buffer.get(10) is None
    # The same when the later chunk arrives first: order of starts, not of arrival.
    buffer = ReferenceBuffer()
    buffer.add(*_chunk(50, 100, offset=0.5))
    buffer.add(*_chunk(0, 100))
    assert buffer.get(60) == (60.0, -60.0)


def test_if_a_step_is_looked_up_then_older_chunks_are_forgotten_and_a_gap_waits():
    buffer = ReferenceBuffer()
    for start in (0, 10, 20, 40):                 # 30..39 missing
        buffer.add(*_chunk(start, 10))
    assert buffer.get(25) == (25.0, -25.0)
    assert buffer.get(5) is None                  # chunks before the one used are dropped
    assert buffer.get(35) is None                 # the gap: no stale setpoint reused
    assert buffer.get(45) == (45.0, -45.0)
    assert len(buffer._chunks) == 1


def test_if_a_chunk_has_axes_of_different_lengths_then_one_clear_error_names_it():
    with pytest.raises(ValueError, match='reference chunk at step 7: x has 3 samples, y has 2'):
        ReferenceBuffer().add(7, [0.0, 1.0, 2.0], [0.0, 1.0])

"""The analysis read in blocks (issue 27, part 2): the same numbers as the whole recording
in memory (test_streaming_oracle: the code at fb7a9c5), memory that does not grow with the
run, and plots decimated by min/max envelopes.

The recordings here are written ROS-free (BagWriter, rosbags' serialiser): sample blocks of
uneven sizes, the reference ahead of the plant, diagnostics every few steps with estimates,
a real-time run's lateness, a repeated block, a stranger's message, split into files. The
test marked ``long`` compares real recordings of several experiments run through the nodes.
"""

import dataclasses
import math
import tracemalloc

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

import test_streaming_oracle as oracle
from pos_analysis.comparison import compare_recordings, first_divergence
from pos_analysis.deadline import DeadlineAccumulator, deadline_stats
from pos_analysis.envelope import Envelope
from pos_analysis.metrics import ExactSum, TrackingAccumulator
from pos_analysis.signals import read_signals, signal_blocks
from pos_analysis.summary import (analyse_recording, format_summary, load_run, load_signals,
                                  summarize)
from pos_recording.bag import EXPERIMENT_RECORD, qos_to_yaml
from pos_recording.bag_writer import BagWriter
from pos_recording.msgdefs import MessageDefinitions

QOS = qos_to_yaml('keep_all', 0, 'reliable', 'volatile')
PLANT = 'pos_pointing_msgs/msg/PlantSamples'
CONTROLLER = 'pos_pointing_msgs/msg/ControllerSamples'
REFERENCE = 'pos_pointing_msgs/msg/ReferenceChunk'
STATUS = 'pos_pointing_msgs/msg/ExperimentStatus'
TOKEN = 7
TS = 1e-4
PARAMETERS = 5              # estimates per diagnostics row
# The worst relative difference of an RMS from an exact sum against numpy's pairwise mean
# (ExactSum's docstring: (16 + 3 + log2(n / 128)) 2^-53 for the sum, half that after the
# square root, plus the division's and the root's own roundings, the same in both).
RMS_BOUND = 1e-14


def _store():
    definitions = MessageDefinitions()
    store = get_typestore(Stores.ROS2_JAZZY)
    for name in (PLANT, CONTROLLER, REFERENCE, STATUS):
        store.register(get_types_from_msg(definitions.text(name), name))
    return store


def write_recording(path, steps: int, seed: int, realtime: bool = True, split_bytes=0,
                    change_at=None, block_steps=None, cut_at=None):
    """A recording of ``steps`` steps: plant blocks of 1-700 steps (or all of
    ``block_steps``), controller blocks of the
    same steps, diagnostics every 3rd step, the reference 2,000 steps ahead in chunks, a
    repeated plant block, a stranger's block, the orchestrator's FINISHED status. With
    ``change_at``, the truth at that step is moved by one ulp; with ``cut_at``, no block
    starts at or after that step (the same numbers, ended early)."""
    rng = np.random.default_rng(seed)
    store = _store()
    types = store.types
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=0, nanosec=0), frame_id='')
    t = np.arange(steps) * TS
    reference = 600e-6 * np.column_stack([np.cos(2 * np.pi * t), np.sin(2 * np.pi * t)])
    truth = reference + 3e-6 * rng.standard_normal((steps, 2))
    if change_at is not None:
        truth[change_at, 0] = np.nextafter(truth[change_at, 0], 1.0)
    u = rng.uniform(-5, 5, (steps, 2))
    f64 = np.float64

    def plant(start, stop, token=TOKEN):
        n = stop - start
        fields = dict(
            header=header, run_token=token, start_step=start, step_period_s=TS,
            theta_x_rad=truth[start:stop, 0].copy(), theta_y_rad=truth[start:stop, 1].copy(),
            omega_x_rad_s=rng.standard_normal(n), omega_y_rad_s=rng.standard_normal(n),
            u_applied_x_v=u[start:stop, 0].copy(), u_applied_y_v=u[start:stop, 1].copy(),
            stack_voltage_v=rng.uniform(0, 120, 4 * n), hysteresis_state=rng.random(3 * n),
            hysteresis_size=3, hysteresis_layout='a,b,c',
            antenna_loaded=np.zeros(n, dtype=bool), disturbance_x_rad=np.zeros(n, f64),
            disturbance_y_rad=np.zeros(n, f64),
            measured_x_rad=truth[start:stop, 0] + 1e-7,
            measured_y_rad=truth[start:stop, 1].copy(),
            sensor_displacement_m=rng.standard_normal(4 * n), sensor_layout='x_a,x_b,y_a,y_b',
            rejected_kinds=['stale'], rejected_counts=np.array([start], dtype=np.uint64),
            lateness_ns=(rng.lognormal(6, 2, n).astype(np.int64) if realtime
                         else np.zeros(0, np.int64)),
            missed=(rng.random(n) < 0.05) if realtime else np.zeros(0, bool),
            io_latency_ns=(rng.lognormal(4, 1, n).astype(np.int64) if realtime
                           else np.zeros(0, np.int64)))
        return types[PLANT](**{k: v for k, v in fields.items()
                               if k in types[PLANT].__dataclass_fields__})

    def controller(start, stop):
        n = stop - start
        at = np.arange(start + (-start) % 3, stop, 3)
        m = len(at)
        return types[CONTROLLER](
            header=header, run_token=TOKEN, start_step=start, step_period_s=TS,
            u_x_v=u[start:stop, 0].copy(), u_y_v=u[start:stop, 1].copy(),
            saturated_x=np.zeros(n, bool), saturated_y=rng.random(n) < 0.1,
            source=np.full(n, 2, np.uint8), diagnostics_step=at.astype(np.uint64),
            health=np.zeros(m, np.uint8), reference_x_rad=reference[at, 0].copy(),
            reference_y_rad=reference[at, 1].copy(), measured_x_rad=truth[at, 0].copy(),
            measured_y_rad=truth[at, 1].copy(), terms=rng.standard_normal(2 * m),
            term_count=2, term_layout='p,q', parameters=rng.standard_normal(PARAMETERS * m),
            parameter_count=PARAMETERS, parameter_layout='x:y(1),x:y(2),x:u(0),x:u(1),x:1',
            covariance_diagonal=rng.random(PARAMETERS * m), variance_count=PARAMETERS,
            covariance_trace=rng.random(m), prediction_error_x_rad=rng.standard_normal(m),
            prediction_error_y_rad=rng.standard_normal(m), rejected_kinds=[],
            rejected_counts=np.zeros(0, np.uint64))

    def chunk(start, stop):
        return types[REFERENCE](header=header, run_token=TOKEN, start_step=start,
                                step_period_s=TS, theta_x_rad=reference[start:stop, 0].copy(),
                                theta_y_rad=reference[start:stop, 1].copy())

    status = types[STATUS](
        header=header, run_token=TOKEN, experiment='x', reporter='/orchestrator', state=3,
        step=steps, total_steps=steps, step_period_s=TS, wall_time_s=12.5,
        real_time_factor=steps * TS / 12.5, cpu_time_s=1.0, peak_rss_bytes=1 << 26,
        nodes=[], topics=[], message_counts=np.zeros(0, np.uint64),
        guid_prefix=np.zeros(0, np.uint8), subscribed_topics=[], seed=1, message='')
    with BagWriter(path, max_file_size_bytes=split_bytes) as bag:
        bag.add_metadata(EXPERIMENT_RECORD, {'seed': '1', 'run_token': str(TOKEN)})
        connections = {topic: bag.add_connection(topic, kind, QOS) for topic, kind in (
            ('/pos/plant/samples', PLANT), ('/pos/controller/samples', CONTROLLER),
            ('/pos/reference', REFERENCE), ('/pos/status', STATUS))}
        time_ns = [1000]

        def write(topic, kind, message):
            time_ns[0] += 1000
            bag.write(connections[topic], time_ns[0],
                      bytes(store.serialize_cdr(message, kind)), time_ns[0])

        sent = 0
        ahead = min(2000, steps)
        write('/pos/reference', REFERENCE, chunk(0, ahead))
        start = 0
        repeated = False
        while start < (steps if cut_at is None else min(steps, cut_at)):
            stop = min(steps, start + (block_steps or int(rng.integers(1, 700))))
            if ahead < min(steps, stop + 2000):
                new = min(steps, stop + 2000)
                write('/pos/reference', REFERENCE, chunk(ahead, new))
                ahead = new
            write('/pos/plant/samples', PLANT, plant(start, stop))
            if not repeated and start > steps // 2:
                write('/pos/plant/samples', PLANT, plant(start, stop))   # sent again
                write('/pos/plant/samples', PLANT, plant(start, stop, token=99))  # a stranger
                repeated = True
            write('/pos/controller/samples', CONTROLLER, controller(start, stop))
            sent += stop - start
            start = stop
        write('/pos/status', STATUS, status)
    return path


@pytest.fixture(scope='module')
def recordings(tmp_path_factory):
    root = tmp_path_factory.mktemp('streaming')
    return {'realtime': write_recording(root / 'realtime', 3_210, seed=1, split_bytes=1 << 19),
            'lockstep': write_recording(root / 'lockstep', 2_001, seed=2, realtime=False)}


def _nan_as_nan(value):
    """``value`` (a summary's dict) with every NaN as the string 'nan', so that == holds
    where both have NaN (NaN != NaN, and two NaN objects are not the same one)."""
    if isinstance(value, dict):
        return {k: _nan_as_nan(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_nan_as_nan(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return 'nan'
    return value


def _same_summary(streamed, whole):
    """The summaries equal, the RMS to RMS_BOUND (relative) and everything else exactly."""
    a, b = streamed.as_dict(), whole.as_dict()
    for axis in 'xy':
        ra = a['tracking_error_urad'][axis].pop('rms')
        rb = b['tracking_error_urad'][axis].pop('rms')
        assert abs(ra - rb) <= RMS_BOUND * rb, (axis, ra, rb)
    a.pop('bag'), b.pop('bag')
    assert _nan_as_nan(a) == _nan_as_nan(b)


@pytest.mark.parametrize('kind', ['realtime', 'lockstep'])
def test_if_a_recording_is_read_in_blocks_then_its_summary_is_the_whole_recordings(
        recordings, kind):
    """Blocks of 1,000 steps, so the recording is handed on in several blocks, the
    repeated block inside the holdback: the same summary as fb7a9c5's in-memory path."""
    bag = recordings[kind]
    whole = summarize(oracle.old_load_run(bag), (0.1, 0.6))
    old = oracle.old_load_run(bag)
    expected = oracle.old_tracking_error_stats(old.steps, old.truth_rad, old.reference_rad,
                                               TS, (0.1, 0.6))
    streamed, traces = analyse_recording(bag, (0.1, 0.6), block_rows=1000)
    _same_summary(streamed, whole)
    for axis, (peak, rms, samples) in expected.items():
        stats = streamed.errors[axis]
        assert stats.max_abs_urad == peak and stats.samples == samples
        assert abs(stats.rms_urad - rms) <= RMS_BOUND * rms
    assert streamed.steps == len(oracle.read_signals(bag).truth)
    assert streamed.foreign == {'/pos/plant/samples': 1}
    if kind == 'realtime':
        assert streamed.deadline == old.deadline       # the percentiles to the last bit
        assert streamed.deadline.steps == 3_210
    else:
        assert streamed.deadline is None
    assert format_summary(analyse_recording(bag, (0.1, 0.6))[0]).splitlines()[1:] == \
        format_summary(whole).splitlines()[1:]
    assert not [note for note in streamed.notes if note.startswith('LATE')]


def test_if_the_window_misses_the_recording_then_the_default_window_is_read_again(
        recordings):
    bag = recordings['lockstep']
    streamed, _ = analyse_recording(bag, (5.0, 9.0), block_rows=1000)
    _same_summary(streamed, summarize(load_run(bag), (5.0, 9.0)))   # load_run: fb7a9c5's
    end_s = 2_001 * TS                                # the recorded run's end
    assert streamed.window_s == (min(1.0, end_s / 4), end_s)


def test_if_tables_are_read_in_blocks_then_they_equal_the_whole_recordings(recordings):
    """Every table, every column, bit for bit (NaN as NaN); the diagnostics carry their
    step's command (source, u) besides."""
    bag = recordings['realtime']
    old = oracle.read_signals(bag)
    new = read_signals(bag)
    blocks = {}
    for block in signal_blocks(bag, block_rows=1000):
        blocks.setdefault(block.table, []).append(block)
    for name in ('truth', 'measurement', 'command', 'diagnostics', 'reference', 'deadline'):
        a, b = getattr(old, name), getattr(new, name)
        streamed = np.concatenate([block.steps for block in blocks[name]])
        assert np.array_equal(a.steps, b.steps) and np.array_equal(a.steps, streamed), name
        for column, values in a.columns.items():
            pieces = np.concatenate([block[column] for block in blocks[name]])
            assert np.array_equal(values, b[column], equal_nan=True), (name, column)
            assert np.array_equal(values, pieces, equal_nan=True), (name, column)
    for name in ('topic_counts', 'foreign', 'rejected', 'sample_period_s', 'run_token',
                 'hysteresis_layout', 'term_layout', 'parameter_layout'):
        assert getattr(old, name) == getattr(new, name), name
    at = np.searchsorted(new.command.steps, new.diagnostics.steps)
    assert np.array_equal(new.diagnostics['u'], new.command['u'][at])
    assert np.array_equal(new.diagnostics['source'], new.command['source'][at])


def test_if_signals_are_loaded_then_they_equal_fb7a9c5s_and_a_rerun_compares_in_blocks(
        recordings, tmp_path):
    bag = recordings['realtime']
    old = oracle.old_load_signals(bag)
    new = load_signals(bag)
    assert old.keys() == new.keys()
    for name in old:
        assert np.array_equal(old[name], new[name], equal_nan=True), name
    assert compare_recordings(bag, bag, block_rows=1000) == first_divergence(old, old)
    bag = recordings['lockstep']
    old = oracle.old_load_signals(bag)
    changed = write_recording(tmp_path / 'changed', 2_001, seed=2, realtime=False,
                              change_at=1_234)
    # The other recordings by the new reading, which equals the old one (above).
    expected = first_divergence(old, load_signals(changed))
    # The truth, and the measurement recorded beside it, part at step 1,234.
    assert expected.step == 1_234 and expected.signal == 'measurement'
    assert compare_recordings(bag, changed, block_rows=1000) == expected


@pytest.mark.long
def test_if_one_recording_is_shorter_then_the_comparison_is_the_whole_arrays(
        recordings, tmp_path):
    """Recordings of different lengths (and numbers), read side by side in blocks, either
    way round: first_divergence of the whole arrays."""
    bag = recordings['lockstep']
    old = load_signals(bag)
    shorter = write_recording(tmp_path / 'shorter', 2_001, seed=2, realtime=False,
                              cut_at=1_500)
    expected = first_divergence(old, load_signals(shorter))
    assert 1_500 <= expected.step < 2_001        # equal up to where the shorter one ends
    assert compare_recordings(bag, shorter, block_rows=1000) == expected
    assert compare_recordings(shorter, bag, block_rows=1000) == first_divergence(
        load_signals(shorter), old)


def test_if_an_exact_sum_is_cut_anyhow_then_it_is_the_correctly_rounded_sum():
    """Against math.fsum (Shewchuk: correctly rounded), cut into uneven blocks, with
    subnormals, cancellation and numbers of both signs; and within RMS_BOUND's premise of
    numpy's pairwise sum."""
    rng = np.random.default_rng(5)
    for n in (1, 8, 129, 10_000, 30_001):
        values = rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n)
        values[::7] = 5e-324
        total = ExactSum()
        for piece in np.array_split(values, rng.integers(1, 9)):
            total.add(piece)
        assert total.value() == math.fsum(values)
        squares = (rng.standard_normal(n) * 3e-6) ** 2
        exact = ExactSum()
        exact.add(squares)
        assert abs(exact.value() - np.sum(squares)) <= 40 * 2**-53 * exact.value()
    special = ExactSum()
    special.add([1.0, np.inf])
    assert special.value() == np.inf
    special.add([-np.inf])
    assert math.isnan(special.value())


def test_if_tracking_is_accumulated_in_blocks_then_it_does_not_depend_on_the_cut():
    rng = np.random.default_rng(3)
    steps = np.arange(50_000)
    truth = 1e-5 * rng.standard_normal((50_000, 2))
    reference = np.zeros((50_000, 2))
    whole = TrackingAccumulator(TS, (0.5, 4.0))
    whole.add(steps, truth, reference)
    cut = TrackingAccumulator(TS, (0.5, 4.0))
    for piece in np.array_split(steps, 17):
        cut.add(steps[piece], truth[piece], reference[piece])
    assert cut.result() == whole.result()
    expected = oracle.old_tracking_error_stats(steps, truth, reference, TS, (0.5, 4.0))
    for axis, (peak, rms, samples) in expected.items():
        assert whole.result()[axis].max_abs_urad == peak
        assert whole.result()[axis].samples == samples == 35_001
        assert abs(whole.result()[axis].rms_urad - rms) <= RMS_BOUND * rms


@pytest.mark.parametrize('seed', range(6))
def test_if_deadlines_are_accumulated_in_blocks_then_the_percentiles_are_numpys(seed):
    """Heavy-tailed lateness with ties and negative values, the order statistics found by
    narrowing (few values collected at a time), against np.percentile bit for bit."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 100_000))
    lateness = rng.lognormal(7, 2.5, n).astype(np.int64) - 500
    lateness[rng.random(n) < 0.4] = 20
    missed = rng.random(n) < rng.uniform(0, 0.9)
    expected = oracle.old_deadline_stats(lateness, missed)
    assert deadline_stats(lateness, missed) == expected
    io_latency = rng.lognormal(5, 1.5, n).astype(np.int64)
    io_p50, io_p999 = np.percentile(io_latency, [50.0, 99.9]) / 1e3
    with_io = dataclasses.replace(expected, p50_io_us=float(io_p50), p999_io_us=float(io_p999),
                                  max_io_us=float(io_latency.max()) / 1e3)
    assert deadline_stats(lateness, missed, io_latency) == with_io
    for io in (None, io_latency):
        with DeadlineAccumulator() as accumulator:
            accumulator._lateness._COLLECT = 1000           # narrow in several reads
            if io is not None:
                accumulator._io._COLLECT = 1000
            for piece in np.array_split(np.arange(n), int(rng.integers(1, 40))):
                accumulator.add(lateness[piece], missed[piece],
                                None if io is None else io[piece])
            assert accumulator.result() == (expected if io is None else with_io)


def test_if_steps_outgrow_the_columns_then_the_envelope_is_min_max_per_column():
    rng = np.random.default_rng(4)
    steps = np.arange(100_003)
    values = rng.standard_normal((100_003, 3))
    envelope = Envelope(3, columns=64)
    order = rng.permutation(len(steps))               # any order of arrival
    for piece in np.array_split(order, 13):
        envelope.add(steps[piece], values[piece])
    width = envelope.steps_per_column
    assert width == 1024                              # 64..128 columns of 2^k steps
    t, low, high = envelope.columns(TS)
    assert len(t) == -(-100_003 // width)
    for column in (0, 17, len(t) - 1):
        rows = values[column * width:(column + 1) * width]
        assert np.array_equal(low[column], rows.min(axis=0))
        assert np.array_equal(high[column], rows.max(axis=0))
        assert t[column] == column * width * TS
    short = Envelope(1, columns=64)
    short.add(np.arange(100), np.arange(100.0))
    assert short.steps_per_column == 1 and np.array_equal(short.columns(TS)[1][:, 0],
                                                          np.arange(100.0))


def test_if_the_recording_is_longer_then_the_streamed_reading_holds_no_more_rows(tmp_path):
    """The rows a table holds while a recording is read in blocks (sampled after every
    block): at most two blocks (of 500 rows) and one message (250 steps), for a recording
    and one 4 times as long alike."""
    from pos_analysis.signals import RecordingSignals
    from pos_analysis.summary import _aligned_blocks
    held = {}
    for steps in (2_000, 8_000):
        bag = write_recording(tmp_path / f'r{steps}', steps, seed=6, block_steps=250)
        signals = RecordingSignals()
        most = 0
        for _ in _aligned_blocks(bag, signals, block_rows=500):
            most = max(most, max(table.pending for table in signals.tables()))
        held[steps] = most
    assert all(2 * 500 <= rows <= 2 * 500 + 250 for rows in held.values()), held


@pytest.mark.long
def test_if_the_recording_is_longer_then_the_streamed_analysis_needs_no_more_memory(
        tmp_path, monkeypatch):
    """Python's allocations (tracemalloc's peak) while a recording and one 4 times as long
    are analysed: within 10 % of each other, and far below what the whole recording in
    memory takes. (The lateness is read back 1,000 values at a time and sorted once 1,000
    remain, so that recordings this short show the bound the long ones have; the blocks
    are of one size, so that the two recordings hold the same rows at their peaks.)"""
    import pos_analysis.deadline
    import pos_analysis.envelope
    monkeypatch.setattr(pos_analysis.deadline._OnDisk, '_CHUNK', 1000)
    monkeypatch.setattr(pos_analysis.deadline._OnDisk, '_COLLECT', 1000)
    monkeypatch.setattr(pos_analysis.envelope, 'CELLS', 500)   # the paths' raster full too
    short = write_recording(tmp_path / 'short', 8_000, seed=6, block_steps=250)
    long = write_recording(tmp_path / 'long', 32_000, seed=6, block_steps=250)
    peaks = {}
    for name, bag in (('short', short), ('long', long), ('whole', long)):
        tracemalloc.start()
        if name == 'whole':
            load_run(bag)
        else:
            analyse_recording(bag, (0.0, 10.0), block_rows=1000)
        peaks[name] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peaks['long'] <= 1.1 * peaks['short'], peaks
    assert peaks['long'] < 0.5 * peaks['whole'], peaks


def test_if_rows_come_later_than_the_holdback_then_the_summary_says_so(recordings):
    """The repeated block comes up to 700 steps after its first sending: held back 1,000
    steps it is read (the last sending kept, as the whole recording keeps it); held back
    100 steps, its rows are late, counted and named in a note, and the first kept."""
    bag = recordings['realtime']
    summary, _ = analyse_recording(bag, (0.1, 0.6), block_rows=100)
    late = [note for note in summary.notes if note.startswith('LATE')]
    assert late and 'truth' in late[0] and 'not analysed' in late[0]


def test_if_a_recording_is_damaged_then_the_streamed_analysis_is_one_bag_error(tmp_path):
    from pos_recording.errors import BagError
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='no such recording'):
        analyse_recording(tmp_path / 'empty', (0.0, 1.0))


@pytest.mark.long
def test_if_a_recording_is_summarised_with_plots_then_each_plot_states_its_decimation(
        recordings, tmp_path, capsys):
    """``summarize --plots`` reads in blocks and draws from the envelopes: tracking, control
    and the estimates (the recording has them); the figure's caption names the rule."""
    from pos_analysis.plots import _rule
    from pos_analysis.summarize import main
    assert main([str(recordings['realtime']), '--plots', str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert 'deadline      lateness p50' in printed
    for name in ('tracking.png', 'control.png', 'estimates.png'):
        assert (tmp_path / name).stat().st_size > 10_000, name
    assert _rule(1) == 'every sample' and _rule(16) == 'min-max of each 16 steps'


def test_if_the_recording_is_missing_then_summarize_says_so_in_one_line(tmp_path, capsys):
    from pos_analysis.summarize import main
    assert main([str(tmp_path / 'nothing')]) == 1
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and 'nothing' in error[0] and 'no such recording' in error[0]


def test_if_a_recording_is_fingerprinted_in_blocks_then_the_digests_are_the_whole_arrays(
        recordings):
    """tools/fingerprint.py hashes the rows block by block: the SHA-256 of fb7a9c5's whole
    arrays' bytes."""
    import hashlib
    import importlib.util
    from harness import ROOT
    spec = importlib.util.spec_from_file_location('fingerprint', ROOT / 'tools' /
                                                  'fingerprint.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    bag = recordings['realtime']
    old = oracle.old_load_signals(bag)
    assert module.fingerprint(bag) == {
        name: (len(old[name]), hashlib.sha256(np.ascontiguousarray(
            old[name], dtype=np.float64).tobytes()).hexdigest()) for name in old}


def test_if_one_table_runs_far_ahead_then_the_join_gives_the_shared_steps_in_order():
    """A pace-max run's reference (all of it first, in blocks), the truth after it in small
    blocks with a gap: the joined rows are the steps both have, each with its values."""
    from pos_analysis.signals import Block, StepJoin
    join = StepJoin({'reference': {'reference': 'r'}, 'truth': {'theta': 't'}})
    reference = np.arange(10_000)
    truth = np.setdiff1d(np.arange(9_000), np.arange(4_000, 4_100))   # a gap
    joined = []
    for piece in np.array_split(reference, 7):
        joined.append(join.add(Block('reference', piece, {'reference': piece[:, None] * 2.0})))
    for piece in np.array_split(truth, 90):
        joined.append(join.add(Block('truth', piece, {'theta': piece[:, None] * 3.0})))
    joined.append(join.finish())
    joined = [block for block in joined if block is not None]
    steps = np.concatenate([block.steps for block in joined])
    assert np.array_equal(steps, truth)
    assert np.array_equal(np.concatenate([block['r'] for block in joined])[:, 0], 2.0 * truth)
    assert np.array_equal(np.concatenate([block['t'] for block in joined])[:, 0], 3.0 * truth)
    assert join.rows == {'reference': 10_000, 'truth': len(truth)}


def test_if_a_path_goes_round_many_times_then_the_raster_marks_every_samples_cell():
    """A noisy circle, 200 times round in blocks: every sample lies in a marked cell, no
    marked cell without a sample, and the cells coarsened (powers of two) to the limit."""
    from pos_analysis.envelope import Raster
    rng = np.random.default_rng(8)
    t = np.linspace(0.0, 400 * np.pi, 400_000)
    xy = 600e-6 * np.column_stack([np.cos(t), np.sin(t)]) + 2e-6 * rng.standard_normal(
        (len(t), 2))
    raster = Raster(1e-9, cells=4000)
    for piece in np.array_split(xy, 37):
        raster.add(piece)
    x, y, side = raster.cells()
    assert len(x) <= 4000 and side == 2.0 ** raster.exponent and side > 1e-9
    visited = set(zip(np.floor(xy[:, 0] / side).astype(int).tolist(),
                      np.floor(xy[:, 1] / side).astype(int).tolist(), strict=True))
    assert visited == set(zip(np.round(x / side).astype(int).tolist(),
                              np.round(y / side).astype(int).tolist(), strict=True))
    image, extent = raster.image(side=64)
    assert max(image.shape) <= 64 and image.any()
    assert extent[0] <= xy[:, 0].min() and extent[1] >= xy[:, 0].max()

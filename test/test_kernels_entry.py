"""The laws and the plant stepped from Python through their compiled entry points
(pos_common.compiled.BoundEntry) give the dispatcher's numbers to the bit (ROS-free)."""

import copy
import pickle

import numpy as np
import pytest

from pos_common.compiled import BoundEntry, compiled_entry, is_vector
from pos_common.param_spec import params_file_values
from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_controller.safety import default_safety
from pos_plant_sim.kernels import plant_advance
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import StagePlant, plant_config, plant_config_from_file
from pos_simulation.simulation import simulate
from pos_trajectory.shapes import Ellipse

from harness import ROOT

TS = 1e-4


def _law(name):
    files = [ROOT / 'config' / 'controller_pid.yaml']
    if name == 'mvstc':
        files.append(ROOT / 'config' / 'controller_mvstc.yaml')
    return make_control_law(params_file_values(files, 'controller', PARAMETERS), TS)


def _plant(seed):
    return plant_config_from_file(ROOT / 'config' / 'plant.yaml', TS, seed=seed)


class _Dispatcher:
    """A law whose kernels go through numba's dispatcher every step (what the entry points
    replace): its _entry hands out plain calls."""

    def __init__(self, law):
        self.law = law

    def __call__(self, kernel):
        function = getattr(type(self.law), kernel)
        return lambda state, other, *arguments: function(*arguments)


@pytest.mark.parametrize('name', ['pid', 'mvstc'])
@pytest.mark.parametrize('seed', [1, 2, 3])
def test_if_a_run_is_stepped_through_the_entry_points_then_it_equals_the_dispatchers(name,
                                                                                       seed):
    ellipse = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    fast = simulate(_plant(seed), _law(name), ellipse, 0.05, on_step=lambda k, law: None)
    slow_law = _law(name)
    slow_law._entry = _Dispatcher(slow_law)          # the instance's, not the class's
    slow = simulate(_plant(seed), slow_law, ellipse, 0.05, on_step=lambda k, law: None)
    compiled = simulate(_plant(seed), _law(name), ellipse, 0.05)
    for field in ('truth_rad', 'measured_rad', 'u_v'):
        np.testing.assert_array_equal(getattr(fast, field), getattr(slow, field))
        np.testing.assert_array_equal(getattr(fast, field), getattr(compiled, field))


def test_if_the_plant_advances_through_its_entry_point_then_it_equals_the_dispatchers():
    fast, slow = StagePlant(_plant(4)), StagePlant(_plant(4))
    rng = np.random.default_rng(4)
    for u in rng.uniform(-6.0, 6.0, size=(3000, 2)):     # beyond the limit too
        fast.advance(u)
        slow.reserve(1)
        plant_advance(float(u[0]), float(u[1]), slow.state)
    np.testing.assert_array_equal(fast.state.x, slow.state.x)
    np.testing.assert_array_equal(fast.outputs().measured_rad, slow.outputs().measured_rad)


def test_if_an_input_is_not_a_plain_vector_then_the_dispatcher_takes_the_step():
    law, twin = _law('pid'), _law('pid')
    reference = np.zeros((4, 2))
    reference[:, 0] = 1e-4
    safety, twin_safety = default_safety(law, TS), default_safety(twin, TS)
    applied, twin_applied = np.zeros((2, 2)), np.zeros(2)
    # A column of a 2-D array (not contiguous) and a list: converted or dispatched alike.
    out, _ = law.safe_update(reference[:2, 0], [0.0, 0.0], safety, applied[:, 0])
    twin_out, _ = twin.safe_update(np.array([1e-4, 1e-4]), np.zeros(2), twin_safety,
                                   twin_applied)
    np.testing.assert_array_equal(out.u_v, twin_out.u_v)
    np.testing.assert_array_equal(applied[:, 0], twin_applied)
    assert not is_vector(applied[:, 0]) and is_vector(twin_applied)


def test_if_a_stepped_law_is_copied_or_pickled_then_the_copy_steps_as_the_original():
    law = _law('mvstc')
    for _ in range(3):
        law.update(np.array([1e-5, 0.0]), np.zeros(2))
    for twin in (copy.deepcopy(law), pickle.loads(pickle.dumps(law))):
        ours = copy.deepcopy(law)
        np.testing.assert_array_equal(twin.update(np.array([2e-5, 0.0]), np.zeros(2)).u_v,
                                      ours.update(np.array([2e-5, 0.0]), np.zeros(2)).u_v)
        assert twin.state.theta is not law.state.theta


def test_if_the_state_is_another_object_then_the_entry_is_found_again():
    calls = []

    def kernel(x, out):
        calls.append(1)
        out[0] = x[0] * 2.0

    bound = BoundEntry(kernel)               # a plain function: its own entry
    assert compiled_entry(kernel, 1.0) is kernel
    first, second = np.zeros(1), np.zeros(1)
    bound(first, None, np.array([1.0]), first)
    bound(second, None, np.array([3.0]), second)
    assert (first[0], second[0], len(calls)) == (2.0, 6.0, 2)


def test_if_the_plant_draws_more_noise_then_its_state_keeps_its_numba_types():
    """The loop node keeps the compiled entry it found for the plant across the draws of
    noise (a new state object each time): that is right only while the types stay, for
    every number of rows left over (one row left is C and F contiguous at once)."""
    import numba
    values = dict(PLANT_PARAMETERS.defaults(), sensor_noise_rms_m=1.5e-8,
                  vibration_noise_rms_urad=0.1)
    plant = StagePlant(plant_config(values, TS, 5), noise_rows=1024)
    first, draws = plant.state, 0
    for left in range(0, 1100):
        counts = plant.state.counts[0]
        # Read the noise up to ``left`` rows before its end, as blocks would, then a block
        # that needs more.
        counts['noise_row'] = max(len(plant.state.sensor_noise) - left, 0)
        counts['vibration_row'] = max(len(plant.state.vibration_noise) - left, 0)
        before = plant.state
        plant.reserve(left + 1000)
        draws += plant.state is not before
        assert numba.typeof(plant.state) == numba.typeof(first), left
    assert draws >= 1000


def test_if_the_noise_is_drawn_ahead_then_the_plant_draws_the_same_numbers():
    """The noise drawn ahead between some blocks (the real-time loop's executor does it),
    blocks of any length: the rows each block reads are the plant's without it, and the
    sensor noise is its seed's stream (numpy's Generator, drawn at once)."""
    values = dict(PLANT_PARAMETERS.defaults(), sensor_noise_rms_m=1.5e-8,
                  vibration_noise_rms_urad=0.1)
    plain = StagePlant(plant_config(values, TS, 6), noise_rows=700)
    ahead = StagePlant(plant_config(values, TS, 6), noise_rows=700)
    rng, read = np.random.default_rng(6), []
    for steps in rng.integers(1, 2500, size=30):
        if rng.random() < 0.7:                    # drawn ahead, or not, between blocks
            ahead.draw_noise_ahead(int(rng.integers(1, 3000)))
        for plant in (plain, ahead):
            plant.reserve(steps)
        rows = []
        for plant in (plain, ahead):
            counts = plant.state.counts[0]
            sensor, vibration = int(counts['noise_row']), int(counts['vibration_row'])
            rows.append((plant.state.sensor_noise[sensor:sensor + steps].copy(),
                         plant.state.vibration_noise[vibration:vibration + steps].copy()))
            counts['noise_row'], counts['vibration_row'] = sensor + steps, vibration + steps
        np.testing.assert_array_equal(rows[0][0], rows[1][0])
        np.testing.assert_array_equal(rows[0][1], rows[1][1])
        read.append(rows[1][0])
    sensor_seed = np.random.SeedSequence(6).spawn(2)[0]
    drawn = np.concatenate(read)             # from row 1: step 0's reading took row 0
    np.testing.assert_array_equal(
        drawn, np.random.default_rng(sensor_seed).standard_normal((len(drawn) + 1, 4))[1:])


def test_if_another_thread_draws_ahead_meanwhile_then_the_stream_is_the_same():
    """NoiseStream.take in one thread while another fills ahead (the loop thread and the
    executor): the rows come in the stream's order."""
    import threading
    from pos_plant_sim.disturbance import NoiseStream
    plain_rng, shared_rng = np.random.default_rng(8), np.random.default_rng(8)
    plain = NoiseStream(lambda: plain_rng.standard_normal((64, 4)), 64)
    shared = NoiseStream(lambda: shared_rng.standard_normal((64, 4)), 64)
    stop = threading.Event()

    def fill():
        while not stop.is_set():
            shared.fill_ahead(3)
    filler = threading.Thread(target=fill)
    filler.start()
    try:
        sizes = np.random.default_rng(9).integers(1, 200, size=400)
        taken = [shared.take(int(n)) for n in sizes]
    finally:
        stop.set()
        filler.join()
    np.testing.assert_array_equal(np.concatenate(taken),
                                  np.concatenate([plain.take(int(n)) for n in sizes]))


def test_if_another_thread_makes_the_next_pieces_meanwhile_then_each_block_reads_the_same():
    """StagePlant.draw_noise_ahead in a thread of its own, as the real-time loop's executor
    calls it (drawing, and making the next piece once the current one runs low), while the
    loop thread reserves blocks and reads them: every block's rows are those of a plant
    that draws nothing ahead, and the copy of a piece's rest is made in that other thread."""
    import threading
    values = dict(PLANT_PARAMETERS.defaults(), sensor_noise_rms_m=1.5e-8,
                  vibration_noise_rms_urad=0.1)
    plain = StagePlant(plant_config(values, TS, 7), noise_rows=512)
    ahead = StagePlant(plant_config(values, TS, 7), noise_rows=512)
    stop, takers = threading.Event(), []
    for _, _, stream in ahead._noise_sources:       # who takes each chunk for a piece
        def take(short, take=stream.take):
            takers.append(threading.current_thread())
            return take(short)
        stream.take = take

    def draw():
        while not stop.is_set():
            ahead.draw_noise_ahead(100)
    drawer = threading.Thread(target=draw)
    drawer.start()
    try:
        for steps in np.random.default_rng(7).integers(1, 100, size=600):
            for plant in (plain, ahead):
                plant.reserve(int(steps))
            blocks = []
            for plant in (plain, ahead):
                counts = plant.state.counts[0]
                sensor, vibration = int(counts['noise_row']), int(counts['vibration_row'])
                blocks.append((plant.state.sensor_noise[sensor:sensor + steps].copy(),
                               plant.state.vibration_noise[vibration:vibration + steps].copy()))
                # The loop's compiled block moves the rows on one at a time.
                for _ in range(int(steps)):
                    counts['noise_row'] += 1
                    counts['vibration_row'] += 1
            np.testing.assert_array_equal(blocks[0][0], blocks[1][0])
            np.testing.assert_array_equal(blocks[0][1], blocks[1][1])
    finally:
        stop.set()
        drawer.join()
    assert takers.count(drawer) >= 10

"""The paced loop (pos_realtime, ROS-free) against the lockstep loop, bit for bit; its clock;
its deadline statistics.

A paced run of the circle on the default stage with sensor noise — PID and MVSTC, several
seeds, at pace 1.0 (real time: 0.2 s of wall clock each) and pace max — equals
pos_simulation.simulation.simulate to the last bit (truth, measured, u), whatever the
blocks it is cut into; so do runs where the guard trips and hands over, or MVSTC switches
models (the kernel returns early, the caller reports); so does the simulated stage stepped
from Python through the seam. Every step's lateness is stamped. A
paced block runs with the GIL released: this thread watches its steps being stamped. No
assertion on speed: lateness depends on the machine and its load; only the structure and
the numbers are asserted.
"""

import os
import threading
import time

import numpy as np
import pytest

from harness import ROOT
from pos_common.param_spec import params_file_values
from pos_controller.safety import default_safety
from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_plant_sim.plant import plant_config_from_file
from pos_realtime.clock import monotonic_ns, sleep_until_ns, wait_until_ns
from pos_realtime.deadline import deadline_stats, longest_run
from pos_realtime.loop import TIMING_T0, new_timing, paced_pid, period_ns, record_for, run_paced
from pos_realtime.seam import SimulatedStage
from pos_simulation.simulation import simulate
from pos_trajectory.shapes import Ellipse

TS = 1e-4
CONFIG = ROOT / 'config'
CIRCLE = Ellipse(600e-6, 600e-6, 1.0, 0.0)
NOT_STAMPED = np.iinfo(np.int64).min


def _law(control_law: str, **overrides):
    files = [CONFIG / 'controller_pid.yaml']
    if control_law == 'mvstc':
        files.append(CONFIG / 'controller_mvstc.yaml')
    return make_control_law(params_file_values(files, 'controller', PARAMETERS, overrides), TS)


def _plant(seed=1, **overrides):
    return plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed, overrides=overrides)


def _circle(steps):
    return np.column_stack(CIRCLE.sample(np.arange(steps + 1) * TS))


def _assert_equal_to_lockstep(run, expected, steps):
    assert np.array_equal(run.truth, expected.truth_rad)
    assert np.array_equal(run.measured, expected.measured_rad)
    assert np.array_equal(run.u, expected.u_v)
    assert run.lateness_ns.shape == run.io_latency_ns.shape == run.missed.shape == (steps,)
    assert not np.any(run.lateness_ns == NOT_STAMPED)
    assert not np.any(run.io_latency_ns == NOT_STAMPED)


CASES = [('pid', 1.0, 1), ('pid', 1.0, 2), ('pid', 'max', 3), ('pid', 'max', 4),
         ('mvstc', 1.0, 1), ('mvstc', 1.0, 2), ('mvstc', 'max', 3), ('mvstc', 'max', 4)]


@pytest.mark.parametrize('control_law, pace, seed', CASES,
                         ids=[f'{law}-pace_{pace}-seed{seed}' for law, pace, seed in CASES])
def test_if_the_circle_runs_paced_then_every_number_equals_the_lockstep_run(control_law, pace,
                                                                          seed):
    """0.2 s of the circle, cut into blocks of 700 steps (not a divisor of the run)."""
    duration, steps = 0.2, 2000
    expected = simulate(_plant(seed), _law(control_law), CIRCLE, duration)
    run = run_paced(SimulatedStage(_plant(seed)), _law(control_law), _circle(steps), steps,
                    pace=pace, block_steps=700)
    _assert_equal_to_lockstep(run, expected, steps)
    if pace == 'max':
        assert run.period_ns == 0 and not run.lateness_ns.any() and not run.missed.any()
        assert not run.io_latency_ns.any()
    else:
        assert run.period_ns == 100_000
        assert np.all(run.lateness_ns >= 0)         # a wait never ends before its deadline
        assert np.all(run.io_latency_ns > 0)        # the step's work takes time
        # Both stamps and the flag come from one reading of the clock at the drive's write.
        assert np.array_equal(run.missed, run.lateness_ns + run.io_latency_ns > run.period_ns)
        assert run.wall_s >= (steps - 1) * TS       # the last deadline: t0 + 1999 Ts


@pytest.mark.parametrize('control_law', ['pid', 'mvstc'])
def test_if_the_period_is_shorter_than_the_step_then_missed_is_lateness_plus_io_over_it(
        control_law):
    """Pace 1000 (a 100 ns period, shorter than a step's work and its clock readings): most
    steps miss, and a step is missed exactly when its lateness plus its I/O latency exceed
    the period; the I/O latency is the work between the sensors read and the drive written,
    so its median is far below the lateness a loop this far behind accumulates."""
    steps = 3000
    run = run_paced(SimulatedStage(_plant(5)), _law(control_law), _circle(steps), steps,
                    pace=1000.0, block_steps=1000)
    assert run.period_ns == 100
    assert np.array_equal(run.missed, run.lateness_ns + run.io_latency_ns > run.period_ns)
    assert run.missed.mean() > 0.9 and np.all(run.io_latency_ns > 0)
    assert np.median(run.io_latency_ns) < 0.01 * np.median(run.lateness_ns)


TRIPS = [('scheduled_pid', 1.0), ('model_switch', 'max')]


@pytest.mark.parametrize('case, pace', TRIPS, ids=[case for case, _ in TRIPS])
def test_if_the_guard_trips_or_the_model_switches_then_the_paced_run_reports_as_lockstep(
        case, pace):
    """The supervised kernel returns after the step of a trip (a one-sample sensor delay the
    predictor does not know) or a model switch (the antenna mounted at 0.1 s); the caller's
    report gives the same events and hand-over as the lockstep run, bit for bit after."""
    config, duration, codes = {
        'scheduled_pid': (_plant(sensor_delay_steps=1), 0.25,
                          ['estimator_fallback', 'measurement_delay_suspected']),
        'model_switch': (_plant(antenna_load_at_s=0.1), 0.3, ['model_switch']),
    }[case]
    steps = int(round(duration / TS))
    reference = _law('mvstc')
    expected = simulate(config, reference, CIRCLE, duration)
    paced = _law('mvstc')
    run = run_paced(SimulatedStage(config), paced, _circle(steps), steps, pace=pace)
    events = reference.take_events()
    assert [code for code, _ in events] == codes
    assert paced.take_events() == events
    assert paced.active == reference.active
    _assert_equal_to_lockstep(run, expected, steps)


@pytest.mark.parametrize('control_law', ['pid', 'mvstc'])
def test_if_the_simulated_stage_is_stepped_through_the_seam_then_it_is_the_lockstep_run(
        control_law):
    """read(), the law's update, write(), from Python through the seam: the lockstep
    numbers bit for bit, and the seam's limits and safe drive are the stage's."""
    steps, reference = 500, _circle(500)
    expected = simulate(_plant(5), _law(control_law), CIRCLE, steps * TS)
    stage, law = SimulatedStage(_plant(5)), _law(control_law)
    measured, truth, u = np.empty((steps, 2)), np.empty((steps, 2)), np.empty((steps, 2))
    for k in range(steps):
        assert stage.step_index == k
        measured[k], truth[k] = stage.read(), stage.truth()
        u[k] = law.update(reference[k + 1], measured[k])[0]
        stage.write(u[k])
    stage.close()
    assert np.array_equal(measured, expected.measured_rad)
    assert np.array_equal(truth, expected.truth_rad)
    assert np.array_equal(u, expected.u_v)
    assert stage.limits.drive_limit_v == _plant(5).drive.u_limit_v
    assert np.array_equal(stage.safe_drive_v, [0.0, 0.0])


def test_if_a_paced_block_runs_then_the_gil_is_released_meanwhile():
    """One compiled block of 2,000 steps at real time (0.2 s) on another thread: this thread
    sees its steps stamped one after another while the block runs, which it could not if
    the block held the GIL."""
    steps = 2000
    stage, law = SimulatedStage(_plant()), _law('pid')
    arrays = np.empty((steps, 2)), np.empty((steps, 2)), np.empty((steps, 2))
    lateness = np.full(steps, NOT_STAMPED, dtype=np.int64)
    missed = np.zeros(steps, dtype=bool)
    timing = new_timing(monotonic_ns() + 20_000_000, period_ns(TS, 1.0), 30_000)
    worker = threading.Thread(target=paced_pid, args=(
        0, steps, timing, _circle(steps), law.state, *arrays, lateness,
        np.zeros(steps, dtype=np.int64), missed,
        stage.kernel_state(steps), default_safety(law, TS),
        record_for(law, stage.plant.state, steps, 10)))
    worker.start()
    partial = set()
    while worker.is_alive():
        stamped = int(np.count_nonzero(lateness != NOT_STAMPED))
        if 0 < stamped < steps:
            partial.add(stamped)
        time.sleep(0.005)
    worker.join()
    assert len(partial) >= 3                     # seen mid-block at three different steps
    assert not np.any(lateness == NOT_STAMPED)
    assert timing[TIMING_T0] > 0


def test_if_the_clock_is_read_then_it_is_time_monotonic_ns_and_waits_end_after_deadlines():
    before = time.monotonic_ns()
    now = monotonic_ns()
    after = time.monotonic_ns()
    assert before <= now <= after
    for spin_ns in (0, 30_000, 10**9):                # sleep all the way, both, spin all
        deadline = monotonic_ns() + 2_000_000
        assert wait_until_ns(deadline, spin_ns) >= deadline
    deadline = monotonic_ns() + 1_000_000
    assert sleep_until_ns(deadline) >= deadline
    assert wait_until_ns(monotonic_ns() - 1000, 30_000) >= 0   # already past: no wait


def test_if_a_pace_is_given_then_the_period_follows_or_one_line_says_what_is_allowed():
    assert period_ns(1e-4, 1.0) == 100_000
    assert period_ns(1e-4, 0.1) == 1_000_000
    assert period_ns(1e-4, 'max') == 0
    for bad in (0, -1.0, float('nan'), float('inf'), 'fast', True):
        with pytest.raises(ValueError, match=r"^pace = .*: must be 'max' or a number > 0"):
            period_ns(1e-4, bad)


def test_if_deadline_stats_are_taken_then_they_are_the_hand_computed_ones():
    """Lateness 0, 10, …, 90 µs and missed at steps 2, 5, 6, 7, 9. numpy's linear
    percentile of 10 sorted values at q: position q/100 · 9; p50 at 4.5 → 45 µs; p99 at
    8.91 → 80 + 0.91 · 10 = 89.1 µs; p99.9 at 8.991 → 89.91 µs; max 90 µs; 5 missed, the
    longest run 3 (steps 5-7)."""
    lateness = np.arange(10) * 10_000
    missed = np.zeros(10, dtype=bool)
    missed[[2, 5, 6, 7, 9]] = True
    stats = deadline_stats(lateness[::-1].copy(), missed)   # order does not matter to p
    assert stats.steps == 10
    assert stats.p50_late_us == pytest.approx(45.0, abs=1e-9)
    assert stats.p99_late_us == pytest.approx(89.1, abs=1e-9)
    assert stats.p999_late_us == pytest.approx(89.91, abs=1e-9)
    assert stats.max_late_us == 90.0
    assert stats.missed == 5 and stats.longest_missed_run == 3
    assert stats.missed_ppm == 500_000.0
    assert longest_run([]) == 0 and longest_run([False, False]) == 0
    assert longest_run([True] * 4) == 4 and longest_run([True, False, True, True]) == 2
    empty = deadline_stats(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool))
    assert empty.steps == 0 and empty.missed == 0
    with pytest.raises(ValueError, match='equal length'):
        deadline_stats(np.zeros(3), np.zeros(2, dtype=bool))


@pytest.mark.parametrize('control_law, pace, seed', [('pid', 'max', 1), ('pid', 1.0, 2),
                                                      ('mvstc', 'max', 3)])
def test_if_the_safety_step_trips_in_a_paced_run_then_it_stops_as_the_lockstep_run(
        control_law, pace, seed):
    """The unloaded tuning on the loaded stage (circle_pid_loaded's case) with one sample of
    sensor delay the laws were not told of: the envelope trips; the paced run applies the
    same safety step, so it ramps to 0 V and ends at the same step with the same numbers."""
    from pos_controller.safety import safety_trip
    steps = 2000
    plant = _plant(seed, antenna_load_at_s=0.0, sensor_delay_steps=1)
    lockstep_safety = default_safety(_law(control_law), TS)
    expected = simulate(plant, _law(control_law), CIRCLE, steps * TS, safety=lockstep_safety)
    law = _law(control_law)
    safety = default_safety(law, TS)
    run = run_paced(SimulatedStage(plant), law, _circle(steps), steps, pace=pace,
                    block_steps=500, safety=safety)
    tripped = safety_trip(safety, TS)
    assert tripped is not None and tripped == safety_trip(lockstep_safety, TS)
    assert len(expected.u_v) < steps                  # it stopped: the ramp reached 0 V
    _assert_equal_to_lockstep(run, expected, len(expected.u_v))
    assert np.all(run.u[-1] == 0.0)


def test_if_a_realtime_priority_is_asked_for_then_the_thread_is_on_sched_fifo_or_says_why_not():
    """``realtime_priority``: the calling thread (only it) goes on SCHED_FIFO at that
    priority; where the process may not (no CAP_SYS_NICE), a warning event names the
    parameter and the loop stays on the normal scheduler."""
    from pos_realtime.loop_thread import LoopThread

    class Logger:
        def __init__(self):
            self.lines = []

        def info(self, text):
            self.lines.append(text)

        warning = info

    class Loop(LoopThread):
        def __init__(self):
            self._lock, self._loop_events, self.logger = threading.Lock(), [], Logger()

        def get_logger(self):
            return self.logger

    loop, seen, policy = Loop(), {}, os.sched_getscheduler(0)

    def in_a_thread():
        loop._raise_priority(7)
        seen['policy'] = os.sched_getscheduler(0)
        seen['priority'] = os.sched_getparam(0).sched_priority

    thread = threading.Thread(target=in_a_thread)
    thread.start()
    thread.join()
    assert os.sched_getscheduler(0) == policy        # this thread untouched
    if loop._loop_events:
        (step, code, text, _), = loop._loop_events
        assert code == 'realtime_priority_refused' and text.startswith('realtime_priority = 7')
        assert seen['policy'] == policy
    else:
        assert (seen['policy'], seen['priority']) == (os.SCHED_FIFO, 7)
        assert loop.logger.lines == ["the loop's thread runs on SCHED_FIFO at priority 7"]


def test_if_the_empty_loop_misses_more_than_allowed_in_a_row_then_it_returns_once_there():
    """paced_empty counts the run of missed steps as the paced kernels do (its caller trips
    the safety step, since it has none): every deadline long past, MAX_IN_ROW 3, so it
    returns after step 3, the fourth missed in a row, with DONE and RUN there; called again
    it runs on (the run goes on, it does not return at every step after)."""
    from pos_realtime.loop import TIMING_DONE, TIMING_MAX_IN_ROW, TIMING_RUN, paced_empty
    steps = 20
    timing = new_timing(monotonic_ns() - 10_000_000_000, period_ns(TS, 1.0), 0)
    timing[TIMING_MAX_IN_ROW] = 3
    lateness, io_latency = (np.zeros(steps, dtype=np.int64) for _ in range(2))
    missed = np.zeros(steps, dtype=np.bool_)
    assert paced_empty(0, steps, timing, lateness, io_latency, missed) == 4
    assert (timing[TIMING_DONE], timing[TIMING_RUN]) == (4, 4) and missed[:4].all()
    assert paced_empty(4, steps, timing, lateness, io_latency, missed) == steps
    assert timing[TIMING_RUN] == steps and missed.all()

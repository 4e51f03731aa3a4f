"""The safety step's figures (docs/safety.md), ROS-free, worst cases over seeds.

    python tools/safety_figures.py [--seeds N] [--plot docs/figures/safety_trip.png]

Prints, for MVSTC and the PID on the circle with one and two samples of sensor delay the
law does not know: the cause and time of the trip, the largest true tilt and how long it
stayed outside the envelope (0.2 s of 0 V watched after the ramp); for circle_pid_loaded
the same; for every shipped experiment the largest predicted amplitude and detector value
(margins to the envelope and the detector's floor); and the residual ringing after a trip
from a still stage at 5 V, shaped and not. ``--plot`` draws the delayed MVSTC circle's true
tilt and drive around the trip, and the still-stage trip.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / 'config' / 'experiments'
TS = 1e-4


def _experiment(name, seed, controller=None, plant=None):
    from pos_simulation.experiment import load_experiment
    config = load_experiment(EXPERIMENTS / f'{name}.yaml', {'seed': seed})
    config.nodes['controller'].parameters.update(controller or {})
    config.nodes['plant'].parameters.update(plant or {})
    return config


def _outside(run, envelope):
    tilt = np.abs(run.data.truth_rad).max(axis=1)
    outside = np.nonzero(tilt > envelope)[0]
    return tilt.max(), (outside[-1] - outside[0] + 1) * TS if len(outside) else 0.0


def delay_table(seeds):
    from pos_simulation.simulation import run_experiment
    envelope = 1.3e-3
    print('| law | sensor delay | trip (seeds) | largest true tilt | outside the envelope |')
    print('| --- | --- | --- | --- | --- |')
    cases = [(name, delay) for name in ('circle_mvstc', 'circle_pid') for delay in (1, 2)]
    cases.append(('circle_pid_loaded', 0))
    for name, delay in cases:
        worst_tilt = worst_out = 0.0
        trips = set()
        for seed in seeds:
            run = run_experiment(_experiment(name, seed, plant={'sensor_delay_steps': delay}),
                                 hold_after_ramp_s=0.2)
            tilt, out = _outside(run, envelope)
            worst_tilt, worst_out = max(worst_tilt, tilt), max(worst_out, out)
            trips.add(f'{run.trip.cause} at {run.trip.time_s * 1e3:.1f} ms' if run.trip
                      else 'none')
        print(f'| {name} | {delay} | {", ".join(sorted(trips))} | '
              f'{worst_tilt * 1e6:.0f} urad | {worst_out * 1e3:.1f} ms |', flush=True)


def margin_table(seeds):
    from pos_simulation.simulation import run_experiment
    print('| experiment | largest predicted amplitude | largest rate-term peak | most rises '
          'above the floor | trips |')
    print('| --- | --- | --- | --- | --- |')
    for path in sorted(EXPERIMENTS.glob('*.yaml')):
        amplitude = detector = 0.0
        rises = 0
        trips = []
        for seed in seeds:
            run = run_experiment(_experiment(path.stem, seed))
            amplitude = max(amplitude, run.safety.status[0]['peak_amplitude'].max())
            detector = max(detector, run.safety.detector['largest'].max())
            rises = max(rises, int(run.safety.detector['most_rises'].max()))
            if run.trip:
                trips.append(f'seed {seed}: {run.trip.line()}')
        print(f'| {path.stem} | {amplitude * 1e6:.0f} urad | {detector * 1e6:.1f} urad | '
              f'{rises} | '
              f'{"; ".join(trips[:2]) or "none"}{" …" if len(trips) > 2 else ""} |',
              flush=True)


def still_trip(shaped, seed, hysteresis='none', hold=5000):
    """The true tilt of a stage held at 5 V for 0.5 s, then tripped from outside."""
    from pos_controller.safety import CAUSE_EXTERNAL, safety_state, safety_step, trip
    from pos_plant_sim.plant import StagePlant, plant_config_from_file
    overrides = {} if hysteresis is None else {'hysteresis_model': hysteresis}
    plant = StagePlant(plant_config_from_file(ROOT / 'config' / 'plant.yaml', TS, seed,
                                              overrides))
    state = safety_state(TS, True, shaped=shaped, enabled=False)
    u = np.empty(2)
    truth, drive = [], []
    for k in range(hold + 2000):
        if k == hold:
            trip(state, CAUSE_EXTERNAL, k)
        out = plant.outputs()
        truth.append(out.theta_rad)
        safety_step(out.measured_rad, np.array([5.0, 5.0]), state, u)
        drive.append(u.copy())
        plant.advance(u)
    return np.array(truth), np.array(drive), len(state.ramp)


def ringing_table(seeds):
    print('| ramp | stage | residual ringing after the ramp (of the static change) | '
          'lowest tilt |')
    print('| --- | --- | --- | --- |')
    for shaped in (True, False):
        for hysteresis in ('none', None):
            ring = low = 0.0
            for seed in seeds:
                truth, _, length = still_trip(shaped, seed, hysteresis)
                static = truth[4999]
                tail = truth[5000 + length:]
                swing = (tail.max(axis=0) - tail.min(axis=0)) / 2
                ring = max(ring, float(np.max(swing / static)))
                low = min(low, float(truth[5000:].min()))
            print(f'| {"ZVD-shaped" if shaped else "raised cosine alone"} 1 ms | '
                  f'{"linear" if hysteresis else "Bouc-Wen (shipped)"} | {ring * 100:.2f} % | '
                  f'{low * 1e6:.0f} urad |', flush=True)


def plot(path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from pos_simulation.simulation import run_experiment
    figure, axes = plt.subplots(2, 2, figsize=(11, 6), sharex='col')
    for column, (name, delay) in enumerate((('circle_mvstc', 1), (None, 0))):
        if name:
            run = run_experiment(_experiment(name, 1, plant={'sensor_delay_steps': delay}),
                                 hold_after_ramp_s=0.05)
            t = np.arange(run.data.truth_steps) * TS * 1e3
            truth, drive = run.data.truth_rad, run.data.u_v
            title = (f'{name}, {delay} sample of unconfigured sensor delay: '
                     f'{run.trip.cause} at {run.trip.time_s * 1e3:.1f} ms')
        else:
            truth, drive, _ = still_trip(True, 1)
            truth, drive = truth[4900:5300], drive[4900:5300]
            t = (np.arange(len(truth)) - 100) * TS * 1e3
            title = 'still stage at 5 V, tripped at 0 ms (shaped ramp, linear stage)'
        axes[0, column].plot(t, truth * 1e6, label=['x', 'y'])
        for sign in (1, -1):
            axes[0, column].axhline(sign * 1300, color='k', lw=0.6, ls='--')
        axes[0, column].set_ylabel('true tilt [urad]')
        axes[0, column].set_title(title, fontsize=9)
        axes[0, column].legend()
        axes[1, column].plot(t, drive, label=['u_x', 'u_y'])
        axes[1, column].set_ylabel('drive [V]')
        axes[1, column].set_xlabel('t [ms]')
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    print(f'# wrote {path}')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seeds', type=int, default=5)
    parser.add_argument('--plot', type=Path)
    args = parser.parse_args(argv)
    seeds = range(1, args.seeds + 1)
    delay_table(seeds)
    print()
    ringing_table(seeds)
    print()
    margin_table(seeds)
    if args.plot:
        plot(args.plot)
    return 0


if __name__ == '__main__':
    sys.exit(main())

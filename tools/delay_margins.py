"""Delay margins of the shipped closed-loop experiments: ``make delay-margins``.

Each experiment runs without ROS (``pos_simulation.simulation.run_experiment``); the law as
it stands at the end — the PID's gains, or MVSTC frozen at its converged model
(``pos_simulation.delay_margin.frozen_mvstc_controller``) — is closed around the stage model
of that moment (Eq. 27, or the loaded stage once the antenna is mounted) and its delay margin
computed (``delay_margin_s``: the smallest extra drive delay at which the discrete loop is not
stable). Prints one markdown row per experiment. About a minute.
"""

import math
import sys
from pathlib import Path

from pos_common.param_spec import params_file_values
from pos_controller.pid import IndependentPid
from pos_plant_sim.parameters import PARAMETERS
from pos_plant_sim.plant import plant_config
from pos_simulation.delay_margin import delay_margin_s, frozen_mvstc_controller
from pos_simulation.experiment import load_experiment
from pos_simulation.pid_design import pid_controller
from pos_simulation.simulation import run_experiment
from pos_stage_model.model import eq27_model, loaded_model

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ('circle_pid', 'circle_mvstc', 'circle_mvstc_loaded', 'circle_mvstc_load_switch',
               'ellipse_pid', 'ellipse_mvstc')


def margin_row(name: str) -> str:
    config = load_experiment(ROOT / 'config/experiments' / f'{name}.yaml')
    run = run_experiment(config)
    ts = config.sample_period_s
    law = run.law
    if isinstance(law, IndependentPid):
        controller, which = pid_controller(*law.gains, ts), 'PID'
    elif law.state.counts[0]['fallen_back'] or not law.state.counts[0]['selected_mvstc']:
        return f'| {name} | the guard had fallen back: not analysed | | |'
    else:
        controller, which = frozen_mvstc_controller(law, ts), 'MVSTC frozen at its last model'
    stage_config = plant_config(_plant_values(config), ts, config.seed)
    steps = int(round(config.duration_s / ts))
    loaded = stage_config.load_step <= steps
    model = loaded_model(eq27_model(), stage_config.antenna.loaded_frequency_hz) if loaded \
        else eq27_model()
    result = delay_margin_s(controller, ts, max_delay_s=1e-3, resolution_s=1e-6, model=model)
    margin = ('beyond 1 ms' if math.isinf(result.margin_s)
              else f'{result.margin_s * 1e6:.1f} µs ({result.margin_s / ts:.2f} periods)')
    return (f"| {name} | {which} | {'loaded' if loaded else 'unloaded'} | {margin} |")


def _plant_values(config):
    """The plant's parameter values as its node would load them."""
    node = config.nodes['plant']
    return params_file_values(list(node.params_files), node.fully_qualified_name, PARAMETERS,
                              dict(node.parameters))


def main() -> int:
    print('| experiment | law analysed | stage | delay margin |')
    print('| --- | --- | --- | --- |')
    for name in EXPERIMENTS:
        print(margin_row(name), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())

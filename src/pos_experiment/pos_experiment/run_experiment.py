"""``run_experiment EXPERIMENT.yaml``: run an experiment and print its summary.

Exit status: 0 when the run completed and the recording holds every message; 1 when the
run failed (a node died or stalled: the line says which), lost messages, or the safety
step stopped the stage (``run_experiment: SAFETY STOP at t = …``) — 0 with ``stopped safely
at t = …`` when the experiment file says ``expect: stopped_safely``, and 1 when such an
experiment ran to its end without the stop; 2 for a bad
experiment file or parameter (nothing is written); 130 after Ctrl-C (SIGINT) and 143 after
SIGTERM, as shells expect (the nodes stopped, the bag closed and summarised).
"""

import argparse
import sys
from pathlib import Path

from pos_common.errors import ConfigError
from pos_simulation.experiment import load_experiment, with_live

__all__ = ['main']


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='run_experiment', description=__doc__.splitlines()[0])
    parser.add_argument('experiment', help='experiment YAML file')
    parser.add_argument('--duration-s', type=float, help='override the simulated duration [s]')
    parser.add_argument('--output-dir', help='override the output directory')
    parser.add_argument('--seed', type=int, help='override the seed')
    parser.add_argument('--model', metavar='FILE',
                        help="the stage-model file the controllers start from (identify's "
                             "output; the experiment file's model:)")
    parser.add_argument('--quiet', action='store_true', help='no progress lines')
    parser.add_argument('--no-plots', action='store_true',
                        help='draw no plots at the end (summarize --plots draws them later)')
    parser.add_argument('--live', action='store_true',
                        help='also serve the run to Foxglove on ws://127.0.0.1:8765 (the '
                             "live bridge; a nodes.live entry of the file sets its port)")
    args = parser.parse_args(argv)
    overrides = {key: value for key, value in (('duration_s', args.duration_s),
                                               ('output_dir', args.output_dir),
                                               ('seed', args.seed)) if value is not None}
    if args.model is not None:
        # Relative to the current directory, as a command line's paths are (the file's own
        # model: is relative to the project root).
        overrides['model'] = args.model if args.model.startswith('package://') or not \
            args.model else str(Path(args.model).resolve())
    from pos_experiment.orchestrator import (INTERRUPTED, InterruptSignals, Orchestrator,
                                             print_result)
    try:
        config = load_experiment(args.experiment, overrides)
        if args.live:
            config = with_live(config)
        orchestrator = Orchestrator(config, progress=None if args.quiet else sys.stderr,
                                    plots=not args.no_plots)
    except ConfigError as error:
        print(f'run_experiment: {error}', file=sys.stderr)
        return 2
    with InterruptSignals() as interrupts:
        try:
            result = orchestrator.run()
        except KeyboardInterrupt:      # outside the run's own handling: before or after it
            return interrupts.exit_status
    print_result(result)
    if result.failure == INTERRUPTED:
        print(f'run_experiment: {result.failure}', file=sys.stderr)
        return interrupts.exit_status
    if result.failure is not None:
        print(f'run_experiment: FAILED: {result.failure}', file=sys.stderr)
        return 1 if result.started else 2
    if result.lost:
        print('run_experiment: FAILED: the recording lost messages', file=sys.stderr)
        return 1
    expected = config.expect == 'stopped_safely'
    if result.safety_stop is not None:
        if expected:
            print(f'run_experiment: stopped safely {result.safety_stop}', file=sys.stderr)
            return 0
        print(f'run_experiment: SAFETY STOP {result.safety_stop}', file=sys.stderr)
        return 1
    if expected:
        print('run_experiment: FAILED: expected to stop safely (expect: stopped_safely), '
              'ran to its end', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""``summarize BAG [--window START END] [--plots DIR]``: the summary of a recording.

The metrics and the error window come from the experiment file stored in the recording
(metadata ``pos_experiment``), so the numbers are those the orchestrator printed for the
run; ``--window`` overrides the window. The recording is read in blocks of steps, in
memory that does not grow with its length (:func:`pos_analysis.summary.analyse_recording`).
Exit status 1 for an unreadable recording.
"""

import argparse
import sys


from pos_analysis.settings import metric_settings
from pos_recording.bag import BagReader
from pos_common.errors import ConfigError
from pos_recording.errors import BagError
from pos_analysis.summary import analyse_recording, format_summary

__all__ = ['main', 'stored_analysis']


def stored_analysis(path):
    """(report window, metrics) from the experiment file stored in the bag, else defaults."""
    section = BagReader(path).experiment_section
    window = section.get('report_window_s', (1.0, 4.0))
    return tuple(float(w) for w in window), metric_settings(section.get('metrics'),
                                                            f'{path} (stored experiment)')


def _progress_bar(done: int, total) -> None:
    """A one-line progress bar on stderr while a long bag is read."""
    if not total:
        print(f'\rreading {done} messages', end='', file=sys.stderr, flush=True)
    else:
        filled = int(30 * done / total)
        print(f"\rreading [{'#' * filled}{'.' * (30 - filled)}] {100 * done / total:3.0f} % "
              f'of {total} messages', end='', file=sys.stderr, flush=True)
    if total and done >= total:
        print(file=sys.stderr, flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='summarize', description=__doc__.splitlines()[0])
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--window', nargs=2, type=float, metavar=('START_S', 'END_S'),
                        help='error window [s] (default: the stored experiment\'s)')
    parser.add_argument('--plots', metavar='DIR', help='also draw the plots into DIR')
    args = parser.parse_args(argv)
    try:
        window, metrics = stored_analysis(args.bag)
        summary, traces = analyse_recording(
            args.bag, tuple(args.window) if args.window else window, metrics,
            progress=_progress_bar)
        print(format_summary(summary))
        if args.plots:
            from pos_analysis.plots import write_plots
            for plot in write_plots(traces, summary, args.plots):
                print(f'plot          {plot}')
    except (BagError, ConfigError) as error:
        print(f'summarize: {error}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

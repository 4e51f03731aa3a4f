"""``summarize BAG [--window START END]``: print the summary of a recording."""

import argparse
import sys

from pos_experiment.errors import BagError
from pos_experiment.summary import format_summary, summarize_bag

__all__ = ['main']


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='summarize', description=__doc__.splitlines()[0])
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--window', nargs=2, type=float, default=(1.0, 4.0),
                        metavar=('START_S', 'END_S'), help='error window [s]')
    args = parser.parse_args(argv)
    try:
        print(format_summary(summarize_bag(args.bag, tuple(args.window))))
    except BagError as error:
        print(f'summarize: {error}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

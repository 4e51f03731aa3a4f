"""Another commit of this repository, built beside the work tree, to compare with.

``make numbers BASE=<commit>`` (tools/experiment_figures.py) and ``make bench BASE=<commit>``
(tools/bench.py) both measure a base commit on this machine, in the same run as the work
tree, instead of against numbers stored from another run or machine. This is the one home
of how that base is made and run:

- :func:`build_base` exports the commit with ``git archive`` into a directory and builds it
  with colcon against this venv (its own sources, its own install space);
- :func:`run_in_base` runs a command there, in the base's environment: its
  ``install/setup.bash`` sourced, nothing of the work tree's install space on any path, so
  the base's code runs in its own process and never mixes with this tree's.
"""

import os
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Sequence

ROOT = Path(__file__).resolve().parents[1]

__all__ = ['build_base', 'run_in_base', 'clean_environment']


def clean_environment() -> dict:
    """This environment without the work tree's install space on any path."""
    env = dict(os.environ)
    for name in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'CMAKE_PREFIX_PATH',
                 'LD_LIBRARY_PATH'):
        env.pop(name, None)
    return env


def build_base(commit: str, directory: Path, tool: str) -> None:
    """Export ``commit`` into ``directory`` (an empty directory) and build it with colcon.

    ``tool`` names the caller in the one error line (``numbers``, ``bench``). Exits (via
    SystemExit, with that line) when ``commit`` is no commit of this repository or its build
    fails; the tail of colcon's output goes to stderr first.
    """
    archive = subprocess.run(['git', '-C', str(ROOT), 'archive', commit],
                             capture_output=True, check=False)
    if archive.returncode:
        raise SystemExit(f'{tool}: --base {commit!r}: not a commit of this repository '
                         f'({archive.stderr.decode().strip()})')
    subprocess.run(['tar', '-x', '-C', str(directory)], input=archive.stdout, check=True)
    venv = Path(sys.prefix)
    env = clean_environment()
    env.update(AMENT_PREFIX_PATH=str(venv), CMAKE_PREFIX_PATH=str(venv))
    print(f'# building {commit} in a temporary directory (colcon, about a minute)', flush=True)
    build = subprocess.run(
        ['colcon', '--log-base', 'log', 'build', '--event-handlers', 'console_cohesion-',
         'summary-', '--cmake-args', f'-DPython3_EXECUTABLE={sys.executable}',
         '-DBUILD_TESTING=OFF'], cwd=directory, env=env, capture_output=True, text=True)
    if build.returncode:
        sys.stderr.write(build.stdout[-3000:] + build.stderr[-3000:])
        raise SystemExit(f'{tool}: colcon build of {commit} failed')


def run_in_base(directory: Path, command: Sequence[str], capture: bool = False
                ) -> subprocess.CompletedProcess:
    """Run ``command`` (argv) in the built tree ``directory``, with its install space
    sourced and this venv's prefix on AMENT_PREFIX_PATH (where the ROS wheels are); raises
    CalledProcessError if it fails. ``capture``: keep its stdout (text) in the result."""
    venv = Path(sys.prefix)
    quoted = ' '.join(shlex.quote(part) for part in command)
    script = (f'source {shlex.quote(str(directory))}/install/setup.bash && '
              f'export AMENT_PREFIX_PATH="$AMENT_PREFIX_PATH:{venv}" && exec {quoted}')
    return subprocess.run(['bash', '-c', script], cwd=directory, env=clean_environment(),
                          check=True, text=True,
                          stdout=subprocess.PIPE if capture else None)


"""The entry point every node of the suite shares (Jazzy ``main`` pattern).

It applies the suite's environment (localhost-only discovery) before ``rclpy.init``, spins
the node, turns a configuration error into one line on stderr and exit status 2, and
always destroys the node and shuts the context down, so a SIGINT or SIGTERM ends the node
through its normal ``close()`` (the recorder finalises its bag there).
"""

import faulthandler
import os
import re
import signal
import sys
from typing import Callable, Optional, Sequence

import yaml

from pos_common.env import apply_suite_environment
from pos_common.errors import ConfigError, LockstepError

__all__ = ['run_node', 'make_executor', 'EXECUTORS', 'EXIT_CONFIG_ERROR', 'EXIT_RUNTIME_ERROR']

EXIT_CONFIG_ERROR = 2
_SPIN_TIMEOUT_S = 0.1
EXIT_RUNTIME_ERROR = 3


EXECUTORS = ('events', 'single_threaded')


def make_executor(kind: str = 'events'):
    """The executor a node spins in: ``'events'``, rclpy's EventsExecutor, whose C++ event
    queue dispatches a lockstep message in about two thirds of the SingleThreadedExecutor's
    time (that one rebuilds a wait set of every entity per message; measured by
    ``make bench``), or ``'single_threaded'``. The environment variable ``POS_EXECUTOR``
    overrides the choice for every node. The EventsExecutor does not take raw (serialized)
    subscriptions, so the recorder uses the SingleThreadedExecutor."""
    import rclpy
    choice = os.environ.get('POS_EXECUTOR') or kind
    if choice not in EXECUTORS:
        raise ConfigError(f"environment POS_EXECUTOR = {choice!r}: allowed "
                          + ', '.join(repr(e) for e in EXECUTORS))
    if choice == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return rclpy.executors.SingleThreadedExecutor()


def params_file_problem(argv: Sequence[str]) -> Optional[str]:
    """One line if a ``--params-file`` in ``argv`` cannot be read or is not a YAML mapping
    (rcl would log an error and end in a traceback), else None."""
    argv = list(argv)
    for flag, path in zip(argv[:-1], argv[1:], strict=True):
        if flag != '--params-file':
            continue
        try:
            with open(path, 'rb') as stream:
                document = yaml.safe_load(stream)
        except OSError as error:
            return f'params file {path!r}: cannot read ({error.strerror})'
        except (yaml.YAMLError, UnicodeDecodeError) as error:
            return f'params file {path!r}: not valid YAML ({" ".join(str(error).split())})'
        if document is not None and not isinstance(document, dict):
            return (f'params file {path!r}: expected a mapping of node names to '
                    f'ros__parameters, got a {type(document).__name__}')
    return None


def rcl_error_line(error: Exception) -> str:
    """rcl's initialisation error as one line, without its C source locations."""
    text = ' '.join(str(error).split())
    text = re.sub(r',? at [^,]*\.c(?:pp)?:\d+', '', text)
    return 'cannot start: ' + text.removeprefix('failed to initialize rcl: ').strip()


def run_node(make_node: Callable[[], object], args: Optional[Sequence[str]] = None,
             run: Optional[Callable[[object, object], None]] = None,
             executor_kind: str = 'events') -> int:
    """Create the node with ``make_node()``, spin it until shutdown and return an exit code.

    With ``run``, ``run(node, executor)`` drives the node instead of spinning it forever (a
    replay that ends when its recording does); a TimeoutError it raises is exit status 3.
    The node may define ``close()``; it is called once before the node is destroyed, also
    after SIGINT/SIGTERM.
    """
    apply_suite_environment()
    # `kill -USR1 <pid>` prints every thread's Python stack to the node's log: what a hung
    # node is doing, without a debugger.
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from pos_common.rcl_error import RCLError

    program = os.path.basename(sys.argv[0]) if sys.argv else 'node'
    problem = params_file_problem(sys.argv if args is None else args)
    if problem is None:
        # A SIGINT stops the node through rclpy alone: rclpy.init installs a handler that
        # shuts the context down (the spin ends, close() runs) and then calls the handler it
        # found, unless that is SIG_IGN. With Python's default one the KeyboardInterrupt came
        # after the shutdown, at whatever line the main thread had reached — also inside
        # close() (a recorder exited with -2, its bag half-closed). With SIG_IGN there is
        # none (rclpy's try_shutdown puts SIG_IGN back).
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            rclpy.init(args=args)
        except RCLError as error:              # bad arguments, a params file rcl refuses
            problem = rcl_error_line(error)
    if problem is not None:
        print(f'{program}: {problem}', file=sys.stderr, flush=True)
        return EXIT_CONFIG_ERROR
    node = None
    code = 0
    try:
        try:
            node = make_node()
        except RCLError as error:
            if not rclpy.ok():
                raise                                 # a shutdown while creating
            # rcl refused to create the node (e.g. ROS_SECURITY_ENABLE with a middleware
            # built without DDS Security): one line, not a traceback.
            raise ConfigError('cannot create the node: ' + rcl_error_line(error).removeprefix(
                'cannot start: ')) from None
        executor = make_executor(executor_kind)
        executor.add_node(node)
        if run is None:
            # spin_once in a loop: the EventsExecutor's own spin() (rclpy 7.1) busy-waits
            # in its timer queue without dispatching anything.
            while rclpy.ok():
                executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)
        else:
            run(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass                 # KeyboardInterrupt only if something reinstalled Python's handler
    except ConfigError as error:
        print(f'{program}: {error}', file=sys.stderr, flush=True)
        code = EXIT_CONFIG_ERROR
    except (LockstepError, TimeoutError) as error:
        print(f'{program}: {error}', file=sys.stderr, flush=True)
        code = EXIT_RUNTIME_ERROR
    except Exception:
        if rclpy.ok():
            raise
        # A SIGINT/SIGTERM shut the context down while the executor was building its wait
        # set: rclpy then raises RCLError rather than ExternalShutdownException. A normal
        # shutdown all the same.
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code

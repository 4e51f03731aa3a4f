"""The constants of the suite's messages that ROS-free code needs, in one place.

The cores (control laws, the guard, the analysis of decoded recordings) must not import the
generated message classes, and decoded recordings carry no constants. These mirror
``pos_pointing_msgs``; ``test/test_layers.py`` checks them against the generated classes.
"""

__all__ = ['SOURCE_OPEN_LOOP', 'SOURCE_PID', 'SOURCE_MVSTC', 'HEALTH_OK', 'HEALTH_DEGRADED',
           'HEALTH_FALLBACK', 'HEALTH_FAILED', 'STATE_STARTING', 'STATE_READY',
           'STATE_RUNNING', 'STATE_FINISHED', 'STATE_FAILED', 'STATE_STOPPED',
           'SEVERITY_INFO', 'SEVERITY_WARNING', 'SEVERITY_ERROR', 'MIRRORED']

# DriveCommand.SOURCE_*: the control law that produced a command.
SOURCE_OPEN_LOOP = 0
SOURCE_PID = 1
SOURCE_MVSTC = 2

# ControllerDiagnostics.HEALTH_*: the estimator's health.
HEALTH_OK = 0
HEALTH_DEGRADED = 1
HEALTH_FALLBACK = 2
HEALTH_FAILED = 3

# ExperimentStatus.STATE_*: a node's part in a run.
STATE_STARTING = 0
STATE_READY = 1
STATE_RUNNING = 2
STATE_FINISHED = 3
STATE_FAILED = 4
STATE_STOPPED = 5

# Event.SEVERITY_*
SEVERITY_INFO = 0
SEVERITY_WARNING = 1
SEVERITY_ERROR = 2

MIRRORED = {
    'DriveCommand': ('SOURCE_OPEN_LOOP', 'SOURCE_PID', 'SOURCE_MVSTC'),
    'ControllerDiagnostics': ('HEALTH_OK', 'HEALTH_DEGRADED', 'HEALTH_FALLBACK',
                              'HEALTH_FAILED'),
    'ExperimentStatus': ('STATE_STARTING', 'STATE_READY', 'STATE_RUNNING', 'STATE_FINISHED',
                         'STATE_FAILED', 'STATE_STOPPED'),
    'Event': ('SEVERITY_INFO', 'SEVERITY_WARNING', 'SEVERITY_ERROR'),
}
"""Message type → the names mirrored here (for the test against the generated classes)."""

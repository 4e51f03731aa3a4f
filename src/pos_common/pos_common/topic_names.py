"""The suite's topic names (ROS-free, so cores and analysis can use them)."""

__all__ = ['MEASUREMENT', 'COMMAND', 'TRUTH', 'REFERENCE', 'DIAGNOSTICS', 'STATUS', 'EVENTS',
           'CLOCK', 'RECORDER_STATUS']

MEASUREMENT = '/pos/measurement'
COMMAND = '/pos/command'
TRUTH = '/pos/truth'
REFERENCE = '/pos/reference'
DIAGNOSTICS = '/pos/controller/diagnostics'
STATUS = '/pos/status'
EVENTS = '/pos/events'
CLOCK = '/clock'
RECORDER_STATUS = '/pos/recorder/status'

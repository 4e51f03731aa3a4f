"""The suite's topic names (ROS-free, so cores and analysis can use them)."""

__all__ = ['MEASUREMENT', 'COMMAND', 'TRUTH', 'REFERENCE', 'DIAGNOSTICS', 'PLANT_SAMPLES',
           'CONTROLLER_SAMPLES', 'STATUS', 'EVENTS', 'CLOCK', 'RECORDER_STATUS']

MEASUREMENT = '/pos/measurement'
COMMAND = '/pos/command'
TRUTH = '/pos/truth'
REFERENCE = '/pos/reference'
DIAGNOSTICS = '/pos/controller/diagnostics'
PLANT_SAMPLES = '/pos/plant/samples'
CONTROLLER_SAMPLES = '/pos/controller/samples'
STATUS = '/pos/status'
EVENTS = '/pos/events'
CLOCK = '/clock'
RECORDER_STATUS = '/pos/recorder/status'

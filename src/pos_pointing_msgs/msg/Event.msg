# Something that happened once and deserves a record: a controller fallback, a detected
# stall, a load switch, a parameter change.

uint8 SEVERITY_INFO = 0
uint8 SEVERITY_WARNING = 1
uint8 SEVERITY_ERROR = 2

std_msgs/Header header   # stamp: simulated time of the step it happened at

# The run this message belongs to (the orchestrator's start signal gives it; 0 = none).
uint64 run_token

uint64 step
string source            # fully qualified name of the node that raised it
uint8 severity
string code              # short machine-readable kind, e.g. "estimator_fallback"
string text              # human-readable detail

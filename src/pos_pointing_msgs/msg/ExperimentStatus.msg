# Progress and life cycle of an experiment, from any node taking part (the reporter).
# The orchestrator's RUNNING message is the start signal of a lockstep run.

uint8 STATE_STARTING = 0   # node is up, not yet running
uint8 STATE_READY = 1      # node is wired and waiting for the start signal
uint8 STATE_RUNNING = 2
uint8 STATE_FINISHED = 3   # reporter has done all its steps
uint8 STATE_FAILED = 4
uint8 STATE_STOPPED = 5    # stopped on request before the end

std_msgs/Header header     # stamp: simulated time of the last completed step

# The run this message belongs to (the orchestrator's start signal gives it; 0 = none).
uint64 run_token

string experiment          # experiment name
string reporter            # fully qualified name of the node that sent this
uint8 state

uint64 step                # steps completed by the reporter
uint64 total_steps         # steps of the whole run
float64 step_period_s      # loop period Ts [s]

float64 wall_time_s        # wall-clock time since the reporter started running [s]
float64 real_time_factor   # simulated time / wall time over the run so far
float64 cpu_time_s         # CPU time of the reporter's process since it started [s]
uint64 peak_rss_bytes      # largest resident memory of the reporter's process so far [bytes]

# Nodes taking part (from the orchestrator: the ones publishers wait for before their
# first lockstep message).
string[] nodes

# Per-topic message counts, paired by index: messages published by the reporter on each
# of its topics, or received, for a recorder.
string[] topics
uint64[] message_counts

# Who the reporter is on the DDS graph and what it reads (in every status of a node taking
# part): the GUID prefix that all endpoints of its process share (the first 12 bytes of an
# endpoint's gid) and the topics it subscribes to. A writer's start gate waits for exactly
# these readers of the run's own nodes, so nothing rests on a node name a stranger can choose.
uint8[] guid_prefix
string[] subscribed_topics

# Random seed of the run, as given to the nodes.
uint64 seed

string message             # human-readable detail (error text on FAILED)

"""The live bridge's parameters, apart from the node (ROS-free): the orchestrator can read
them without importing another package's node."""

from pos_common.param_spec import ParamSpec, SpecTable

__all__ = ['PARAMETERS', 'NODE_NAME', 'DEFAULT_ADDRESS', 'DEFAULT_PORT']

NODE_NAME = 'live_bridge'
DEFAULT_ADDRESS = '127.0.0.1'
"""Loopback only: binding beyond the host is the user's explicit choice (docs/live.md says
what that exposes: the run's data and the controller's parameters to anyone who can reach
the port, unauthenticated)."""
DEFAULT_PORT = 8765
"""The Foxglove app's default WebSocket port."""

PARAMETERS = SpecTable((
    ParamSpec('address', DEFAULT_ADDRESS,
              'Address the Foxglove WebSocket server binds to (127.0.0.1: this host only)'),
    ParamSpec('port', DEFAULT_PORT,
              'TCP port of the Foxglove WebSocket server (0: any free port, logged)',
              0, 65535),
    ParamSpec('live_every_steps', 10,
              'Publish the steps that are multiples of this (the decimation; the bag stays '
              'complete)', 1, 10**9),
    ParamSpec('parameter_nodes', ['/controller'],
              "Nodes whose parameters Foxglove's Parameters panel shows and sets, through "
              "each node's own parameter services (a real-time run: ['/loop']); [''] = none"),
    ParamSpec('service_timeout_s', 5.0,
              "How long a parameter get or set waits for the node's answer [s]", 0.1, 600.0),
    ParamSpec('message_backlog_size', 1024,
              'Messages the server buffers per client; a client that reads none loses the '
              'oldest data message once it is full [messages]', 16, 1_000_000),
))

"""The replay node's parameters, apart from the node (ROS-free): the one table it declares,
readable (defaults, ranges, descriptions) without starting ROS."""

from pos_common.param_spec import ParamSpec, SpecTable
from pos_recording.replay import TIME_BASES

__all__ = ['PARAMETERS']

PARAMETERS = SpecTable((
    ParamSpec('bag_path', '', 'Bag directory or .mcap file to replay'),
    ParamSpec('rate', 1.0, 'Playback speed relative to recorded time; 0 = as fast as all '
              'subscribers acknowledge [-]', 0.0, 1000.0),
    ParamSpec('time_base', 'sim', "What 'recorded time' is: 'sim', the messages' own stamps "
              "(simulated time: a 4 s run replays in 4 s at rate 1), or 'wall', when the "
              'recorder received them', choices=TIME_BASES),
    ParamSpec('loop', False, 'Start again at the end'),
    ParamSpec('start_offset_s', 0.0, 'Skip this much recorded time from the start [s]',
              0.0, 1e7),
    ParamSpec('duration_s', 0.0, 'Play this much recorded time; 0 = to the end [s]', 0.0, 1e7),
    ParamSpec('topics', ['*'], "Topics to play; ['*'] = all"),
    ParamSpec('remap', [''], "Remaps '/from:=/to' of recorded topics"),
    ParamSpec('subscribers', 0, 'Wait until every topic has this many readers [-]', 0, 1000),
    ParamSpec('paused', False, 'Start paused (resume or play_next by service)', ),
    ParamSpec('expand_samples', True,
              'Also publish each sample block as the per-step messages it holds '
              '(/pos/truth, /pos/measurement, /pos/command, /pos/controller/diagnostics)'),
    ParamSpec('wait_timeout_s', 60.0, 'Longest wait for subscribers or acknowledgements [s]',
              0.1, 3600.0),
))

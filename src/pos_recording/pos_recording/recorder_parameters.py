"""The recorder node's parameters, apart from the node: the orchestrator reads them from
params files to know what a recorder will record, without importing another package's node."""

from pos_common.param_spec import ParamSpec, SpecTable
from pos_common.topic_names import RECORDED_TOPICS

__all__ = ['PARAMETERS']

PARAMETERS = SpecTable((
    ParamSpec('bag_path', '', 'Bag directory to create (must not exist)'),
    ParamSpec('topics', list(RECORDED_TOPICS), "Topics to record; [''] = none by name"),
    ParamSpec('topics_regex', '',
              'Also record every suite topic whose name matches this regular expression'),
    ParamSpec('exclude_regex', '',
              'Do not record topics whose name matches this regular expression'),
    ParamSpec('chunk_size_bytes', 256 * 1024, 'MCAP chunk size [bytes]', 1024, 64 * 2**20),
    ParamSpec('compression', 'none', 'MCAP chunk compression', choices=('none', 'zstd')),
    ParamSpec('max_bagfile_size_bytes', 0,
              'Start the next MCAP file of the bag once the current one has this many bytes '
              '(0: one file), as ros2 bag record --max-bag-size', 0, 2**62),
    ParamSpec('max_bagfile_duration_s', 0.0,
              'Start the next MCAP file of the bag for a message more than this after the '
              "file's first (0: one file) [s], as ros2 bag record --max-bag-duration",
              0.0, 1e9),
    ParamSpec('status_period_s', 0.2, 'Period of the recorder status [s]', 0.01, 60.0),
    ParamSpec('metadata_json', '',
              'Extra metadata stored in the bag as the MCAP metadata record "pos_experiment" '
              '(a JSON object of strings)'),
))

"""Simulated time of the lockstep loop (ROS-free): step k is at t = k·Ts.

Stamps are integer nanoseconds, computed once here so that every node, the recorder and the
analysis agree on the stamp of a step to the nanosecond.
"""

__all__ = ['step_time_ns', 'stamp_from_ns']

NS_PER_S = 1_000_000_000


def step_time_ns(step: int, sample_period_s: float) -> int:
    """Simulated time of step ``step`` at period ``sample_period_s`` [s], in ns."""
    return round(step * sample_period_s * 1e9)


def stamp_from_ns(stamp, time_ns: int) -> None:
    """Fill a builtin_interfaces/Time (anything with ``sec``, ``nanosec``) from ns (ints)."""
    stamp.sec = int(time_ns // NS_PER_S)
    stamp.nanosec = int(time_ns % NS_PER_S)

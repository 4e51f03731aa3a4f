"""The monotonic clock and the deadline wait, from compiled code without the GIL (numba).

A real-time loop waits for absolute deadlines and stamps each step's lateness inside the
compiled loop, where no Python call is possible. ``clock_gettime`` and ``clock_nanosleep``
are called by their symbol names from intrinsics: the compiled functions hold no address of
this process (a ctypes function pointer would), so they are cached on disk like the other
kernels. CLOCK_MONOTONIC is the clock of ``time.monotonic_ns()``: the two read the same time.

The wait (:func:`wait_until_ns`) sleeps in the kernel until ``spin_ns`` before the deadline
(``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)``: an absolute deadline, so a late wake-up
does not push the next one) and spins on the clock only for the last ``spin_ns``. A sleeping
thread wakes late by the kernel's timer slack (50 µs by default for a normal thread) plus the
scheduler's wake-up latency; :func:`set_timer_slack_ns` lowers the slack of the calling
thread (the loop's). :data:`DEFAULT_SPIN_NS` is the margin measured on the suite's 2-core VM
(docs/realtime.md, ``tools/bench_realtime.py``): with the slack at 1 ns, the sleep alone
wakes late by p50 5.6-13 µs, so a 30 µs margin makes the median wait end on the spin (0.02 µs
late) while spinning at most 30 % of a 100 µs period (two threads spinning a whole period on
2 cores starve everything else). The tail (ms) is the scheduler preempting the thread on a
loaded machine, which no margin short of the whole period avoids.
"""

import ctypes
import os
from typing import Optional

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ['monotonic_ns', 'sleep_until_ns', 'wait_until_ns', 'set_timer_slack_ns',
           'set_realtime_priority', 'CLOCK_MONOTONIC', 'TIMER_ABSTIME', 'DEFAULT_SPIN_NS']

CLOCK_MONOTONIC = 1
"""Linux's clock id of CLOCK_MONOTONIC (<time.h>)."""
TIMER_ABSTIME = 1
"""clock_nanosleep's flag: the time given is absolute (<time.h>)."""
DEFAULT_SPIN_NS = 30_000
"""The deadline wait's spin margin [ns] (see the module's docstring)."""
_PR_SET_TIMERSLACK = 29
"""prctl's option setting the calling thread's timer slack (<linux/prctl.h>)."""
_NS_PER_S = 1_000_000_000


@intrinsic
def _clock_gettime_ns(typingctx, clock_id):
    """clock_gettime(clock_id) as int64 nanoseconds (glibc's, called by symbol name)."""
    signature = types.int64(types.int32)

    def codegen(context, builder, sig, args):
        i64 = ir.IntType(64)
        timespec = ir.LiteralStructType([i64, i64])          # tv_sec, tv_nsec (x86-64)
        function_type = ir.FunctionType(ir.IntType(32), [ir.IntType(32), timespec.as_pointer()])
        function = cgutils.get_or_insert_function(builder.module, function_type,
                                                  'clock_gettime')
        slot = cgutils.alloca_once(builder, timespec)
        builder.call(function, [args[0], slot])
        seconds = builder.load(cgutils.gep_inbounds(builder, slot, 0, 0))
        nanoseconds = builder.load(cgutils.gep_inbounds(builder, slot, 0, 1))
        return builder.add(builder.mul(seconds, ir.Constant(i64, _NS_PER_S)), nanoseconds)
    return signature, codegen


@intrinsic
def _clock_nanosleep_abs(typingctx, clock_id, seconds, nanoseconds):
    """clock_nanosleep(clock_id, TIMER_ABSTIME, {seconds, nanoseconds}, NULL) → its status
    (0, or EINTR when a signal interrupted the sleep: the caller sleeps again)."""
    signature = types.int32(types.int32, types.int64, types.int64)

    def codegen(context, builder, sig, args):
        i32, i64 = ir.IntType(32), ir.IntType(64)
        timespec = ir.LiteralStructType([i64, i64])
        function_type = ir.FunctionType(i32, [i32, i32, timespec.as_pointer(),
                                              timespec.as_pointer()])
        function = cgutils.get_or_insert_function(builder.module, function_type,
                                                  'clock_nanosleep')
        slot = cgutils.alloca_once(builder, timespec)
        builder.store(args[1], cgutils.gep_inbounds(builder, slot, 0, 0))
        builder.store(args[2], cgutils.gep_inbounds(builder, slot, 0, 1))
        return builder.call(function, [args[0], ir.Constant(i32, TIMER_ABSTIME), slot,
                                       ir.Constant(timespec.as_pointer(), None)])
    return signature, codegen


@njit(cache=True, nogil=True)
def monotonic_ns():
    """CLOCK_MONOTONIC now [ns] (the clock of ``time.monotonic_ns``)."""
    return _clock_gettime_ns(np.int32(CLOCK_MONOTONIC))


@njit(cache=True, nogil=True, inline='always')
def sleep_until_ns(deadline_ns):
    """Sleep in the kernel until CLOCK_MONOTONIC reaches ``deadline_ns`` [ns] (≥ 0), again
    after a signal; return the time read on waking [ns] (late by the wake-up latency)."""
    now = monotonic_ns()
    while now < deadline_ns:
        _clock_nanosleep_abs(np.int32(CLOCK_MONOTONIC), deadline_ns // _NS_PER_S,
                             deadline_ns % _NS_PER_S)
        now = monotonic_ns()
    return now


@njit(cache=True, nogil=True, inline='always')
def wait_until_ns(deadline_ns, spin_ns):
    """Wait until CLOCK_MONOTONIC reaches ``deadline_ns`` [ns]: sleep until ``spin_ns``
    before it, then spin on the clock. Return the time read when the wait ended [ns] (at or
    after the deadline: its lateness is the return value minus the deadline). ``spin_ns``
    ≤ 0 sleeps all the way; ≥ the time left spins all the way."""
    now = monotonic_ns()
    if deadline_ns - now > spin_ns:
        now = sleep_until_ns(deadline_ns - max(spin_ns, 0))
    while now < deadline_ns:
        now = monotonic_ns()
    return now


def set_timer_slack_ns(slack_ns: int) -> None:
    """Set the calling thread's timer slack [ns] (Linux ``prctl(PR_SET_TIMERSLACK)``): how
    late the kernel may wake a sleeping thread to batch wake-ups (50 µs by default). Call it
    from the loop's own thread: the slack is per thread.

    Raises
    ------
    OSError
        The kernel refused (not Linux, or ``slack_ns`` < 1).
    """
    if slack_ns < 1:
        raise OSError(f'timer slack = {slack_ns!r} ns: must be at least 1 ns')
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(slack_ns), ctypes.c_ulong(0),
                  ctypes.c_ulong(0), ctypes.c_ulong(0)) != 0:
        error = ctypes.get_errno()
        raise OSError(error, f'prctl(PR_SET_TIMERSLACK, {slack_ns}) failed')


def set_realtime_priority(priority: int) -> Optional[str]:
    """Put the calling thread (only it) on SCHED_FIFO at ``priority`` (1–99): the policy
    ros2_control's controller manager asks for its real-time thread. Return None, or why
    the kernel refused (one line naming ``realtime_priority``: it needs CAP_SYS_NICE or an
    rtprio limit) — the thread then stays on the normal scheduler."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))   # 0: this thread
    except OSError as error:
        return (f'realtime_priority = {priority}: SCHED_FIFO refused ({error.strerror}; needs '
                'CAP_SYS_NICE or an rtprio limit): running on the normal scheduler')
    return None

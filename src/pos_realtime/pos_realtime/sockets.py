"""glibc's socket calls from compiled code: ``ppoll``, ``recv``, ``send`` and ``errno``.

numba intrinsics that call the C library by its symbol names on a socket's descriptor, so a
compiled loop exchanges UDP packets with no Python and without the GIL
(:mod:`pos_realtime.remote_link`; the deadline wait of :mod:`pos_realtime.clock` is made the
same way). ``recv`` and ``send`` never block (MSG_DONTWAIT); ``ppoll_in`` is the one wait.
"""

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ['errno', 'ppoll_in', 'socket_call', 'recv', 'send', 'POLLIN', 'MSG_DONTWAIT',
           'EINTR', 'ECONNREFUSED', 'NS_PER_S']

POLLIN = 1
MSG_DONTWAIT = 0x40
EINTR, ECONNREFUSED = 4, 111
NS_PER_S = 1_000_000_000


@intrinsic
def errno(typingctx):
    """errno of the calling thread (glibc's ``__errno_location``)."""
    signature = types.int32()

    def codegen(context, builder, sig, args):
        i32 = ir.IntType(32)
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(i32.as_pointer(), []), '__errno_location')
        return builder.load(builder.call(function, []))
    return signature, codegen


@intrinsic
def ppoll_in(typingctx, fd, timeout_ns):
    """ppoll({fd, POLLIN}, 1, {timeout}, NULL): blocks until a packet can be read or the
    timeout [ns] has passed; its status."""
    signature = types.int32(types.int64, types.int64)

    def codegen(context, builder, sig, args):
        i16, i32, i64 = ir.IntType(16), ir.IntType(32), ir.IntType(64)
        pollfd = ir.LiteralStructType([i32, i16, i16])
        timespec = ir.LiteralStructType([i64, i64])
        void_p = ir.IntType(8).as_pointer()
        function = cgutils.get_or_insert_function(builder.module, ir.FunctionType(
            i32, [pollfd.as_pointer(), i64, timespec.as_pointer(), void_p]), 'ppoll')
        fds = cgutils.alloca_once(builder, pollfd)
        builder.store(builder.trunc(args[0], i32), cgutils.gep_inbounds(builder, fds, 0, 0))
        builder.store(ir.Constant(i16, POLLIN), cgutils.gep_inbounds(builder, fds, 0, 1))
        builder.store(ir.Constant(i16, 0), cgutils.gep_inbounds(builder, fds, 0, 2))
        slot = cgutils.alloca_once(builder, timespec)
        second = ir.Constant(i64, NS_PER_S)
        builder.store(builder.sdiv(args[1], second), cgutils.gep_inbounds(builder, slot, 0, 0))
        builder.store(builder.srem(args[1], second), cgutils.gep_inbounds(builder, slot, 0, 1))
        return builder.call(function, [fds, ir.Constant(i64, 1), slot,
                                       ir.Constant(void_p, None)])
    return signature, codegen


def socket_call(name):
    """An intrinsic calling ``name`` (recv or send) on (fd, an array's data, bytes) with
    MSG_DONTWAIT; the bytes moved, or −1 (errno: :func:`errno`)."""
    @intrinsic
    def call(typingctx, fd, array, nbytes):
        signature = types.int64(types.int64, array, types.int64)

        def codegen(context, builder, sig, args):
            i32, i64 = ir.IntType(32), ir.IntType(64)
            void_p = ir.IntType(8).as_pointer()
            function = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(i64, [i32, void_p, i64, i32]), name)
            data = context.make_array(sig.args[1])(context, builder, args[1]).data
            return builder.call(function, [builder.trunc(args[0], i32),
                                           builder.bitcast(data, void_p), args[2],
                                           ir.Constant(i32, MSG_DONTWAIT)])
        return signature, codegen
    return call


recv = socket_call('recv')
send = socket_call('send')

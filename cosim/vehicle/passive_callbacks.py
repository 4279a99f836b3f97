"""MuJoCo's passive-force callback, shared by every ``MjData`` of the process.

``mujoco.set_mjcb_passive`` holds one function for the whole process, called by every
``mj_step`` / ``mj_forward`` of every model on every thread. A force element compiled for one
``MjData`` (its array addresses baked into its machine code, e.g. ``cosim.vehicle.tire_force``)
is therefore not installed itself: it is ``register``-ed here, and the one installed function,
``dispatch``, looks the calling ``MjData`` up in a table of (data address, element callback
address) and calls each element registered for it (none, one or several, in table order). So
cars with such elements step at the same time on several threads, each with its own forces.

The table is a fixed int64 array (``CAPACITY`` rows; a free row has data address 0) at an address
baked into ``dispatch``. A row is written with its callback before its data address and cleared
data address first, so a concurrent ``dispatch`` never calls a half-written row. A row lives as
long as its element: ``register`` takes a finalizer on the element, which holds its ``MjData``
(so the data's address cannot be reused by another ``MjData`` while the row exists).
"""

from __future__ import annotations

import threading
import weakref
from contextlib import contextmanager

import mujoco
import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: rows of the table: elements registered at one time in one process
CAPACITY = 256


def _pointer_to(element):
    """An intrinsic turning an integer address into a pointer to ``element`` values (LLVM
    ``inttoptr``), for ``numba.carray``."""

    @intrinsic
    def pointer(typingctx, address):
        if not isinstance(address, types.Integer):
            return None
        signature = types.CPointer(element)(address)

        def codegen(context, builder, sig, args):
            return builder.inttoptr(args[0], context.get_value_type(sig.return_type))

        return signature, codegen

    return pointer


#: ``double_pointer(address)``: a ``double*``; ``int64_pointer``, ``int32_pointer`` likewise
double_pointer = _pointer_to(types.float64)
int64_pointer = _pointer_to(types.int64)
int32_pointer = _pointer_to(types.int32)


@intrinsic
def address_of(typingctx, pointer):
    """A ``void*`` as an integer (LLVM ``ptrtoint``), to compare with a baked address."""
    if not isinstance(pointer, types.RawPointer | types.CPointer):
        return None
    signature = types.intp(pointer)

    def codegen(context, builder, sig, args):
        return builder.ptrtoint(args[0], context.get_value_type(types.intp))

    return signature, codegen


@intrinsic
def call_model_data(typingctx, address, model, data):
    """Call the C function ``void f(const mjModel*, mjData*)`` at the integer ``address`` (a
    registered element, or MuJoCo's ``mj_step``); ``model`` and ``data`` are pointers or
    integer addresses."""
    if not isinstance(address, types.Integer):
        return None
    signature = types.void(address, model, data)

    def codegen(context, builder, sig, args):
        pointer = cgutils.voidptr_t
        function = builder.inttoptr(
            args[0], cgutils.ir.FunctionType(cgutils.ir.VoidType(), [pointer, pointer]).as_pointer()
        )
        operands = [
            builder.inttoptr(value, pointer) if isinstance(kind, types.Integer) else value
            for value, kind in zip(args[1:], sig.args[1:], strict=True)
        ]
        builder.call(function, operands)
        return context.get_dummy_value()

    return signature, codegen


#: (data address, callback address) per row; data address 0: a free row
_table = np.zeros((CAPACITY, 2), dtype=np.int64)
_TABLE = _table.ctypes.data
_lock = threading.Lock()  # between registering threads; dispatch reads without it


@numba.cfunc("void(voidptr, voidptr)")
def dispatch(model_ptr, data_ptr):
    """The installed callback: every element registered for ``data_ptr``."""
    table = numba.carray(int64_pointer(_TABLE), (CAPACITY, 2))
    key = address_of(data_ptr)
    for i in range(CAPACITY):
        if table[i, 0] == key:
            call_model_data(table[i, 1], model_ptr, data_ptr)


def register(owner, data: mujoco.MjData, callback_address: int) -> None:
    """Call the C function at ``callback_address`` as ``data``'s passive-force callback for as
    long as ``owner`` (which holds ``data`` and the function) lives."""
    with _lock:
        free = np.flatnonzero(_table[:, 0] == 0)
        if not free.size:
            raise RuntimeError(f"more than {CAPACITY} passive-force elements at once")
        row = int(free[0])
        _table[row, 1] = callback_address
        _table[row, 0] = data._address
        mujoco.set_mjcb_passive(dispatch.ctypes)
    weakref.finalize(owner, _clear, row)


def _clear(row: int) -> None:
    with _lock:
        _table[row, 0] = 0
        _table[row, 1] = 0


@contextmanager
def suspended():
    """Inside the block no element acts on any ``MjData`` (MuJoCo's callback removed, then
    put back): e.g. the forces of a state without its compiled elements."""
    mujoco.set_mjcb_passive(None)
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(dispatch.ctypes)


def registered(data: mujoco.MjData) -> bool:
    """Whether ``data`` has a registered element."""
    return bool(np.any(_table[:, 0] == data._address))

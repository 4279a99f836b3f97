"""Where MuJoCo struct fields are that the Python bindings give only by value or as views made
afresh: ``mjModel.opt.disableflags`` (an ``int`` property) and ``mjData.efc_pos`` (a
pointer into the arena, which moves when the number of contacts changes).

Compiled code that calls MuJoCo's C functions itself (``cosim.compiled_exchange``) reads and
writes them there. Each offset comes from the struct declarations in ``mujoco.introspect`` laid
out as ``ctypes`` structures (the C layout rules of the platform), and each address is checked
against the bindings before it is given out: ``None`` where a declaration has a type not
mapped here or the check fails.
"""

from __future__ import annotations

import ctypes

import mujoco
from mujoco.introspect import ast_nodes, structs

#: the C types of the declarations' value types
_PRIMITIVES = {
    "mjtNum": ctypes.c_double,
    "float": ctypes.c_float,
    "int": ctypes.c_int,
    "mjtSize": ctypes.c_int64,
    "size_t": ctypes.c_size_t,
    "uintptr_t": ctypes.c_size_t,
    "uint64_t": ctypes.c_uint64,
    "mjtBool": ctypes.c_ubyte,
    "mjtByte": ctypes.c_ubyte,
    "char": ctypes.c_char,
}
_layouts: dict[tuple[str, str | None], type] = {}


def _ctype(declared):
    if isinstance(declared, ast_nodes.PointerType):
        return ctypes.c_void_p
    if isinstance(declared, ast_nodes.ArrayType):
        inner = _ctype(declared.inner_type)
        for extent in reversed(declared.extents):
            inner = inner * extent
        return inner
    if isinstance(declared, ast_nodes.ValueType):
        if declared.name in _PRIMITIVES:
            return _PRIMITIVES[declared.name]
        return _layout(declared.name)
    raise KeyError(repr(declared))


def _layout(name: str, last: str | None = None) -> type:
    """``ctypes`` structure of MuJoCo struct ``name``, up to and including field ``last``."""
    key = (name, last)
    if key not in _layouts:
        fields = []
        for field in structs.STRUCTS[name].fields:
            fields.append((field.name, _ctype(field.type)))
            if field.name == last:
                break
        _layouts[key] = type(name, (ctypes.Structure,), {"_fields_": fields})
    return _layouts[key]


def _offset(name: str, field: str) -> int | None:
    try:
        return getattr(_layout(name, field), field).offset
    except (KeyError, AttributeError):
        return None


def disableflags_address(model: mujoco.MjModel) -> int | None:
    """The address of ``model``'s ``opt.disableflags`` (an ``int``), None if not found. The
    check writes a changed value through the bindings and reads it at the address."""
    opt, flags = _offset("mjModel", "opt"), _offset("mjOption", "disableflags")
    if opt is None or flags is None:
        return None
    address = model._address + opt + flags
    value = ctypes.c_int.from_address(address)
    original = model.opt.disableflags
    found = value.value == original
    model.opt.disableflags = original ^ 1
    found = found and value.value == original ^ 1
    model.opt.disableflags = original
    return address if found else None


def efc_pos_field_offset(model: mujoco.MjModel) -> int | None:
    """The byte offset of ``efc_pos``'s pointer field in any ``MjData`` of ``model``, None if
    not found: at any step, ``ctypes.c_void_p.from_address(data._address + it)`` is where
    ``data.efc_pos`` starts. The check, on a new ``MjData`` after ``mj_forward`` (``model``
    needs at least one constraint row there): it holds where ``efc_pos`` starts, and the
    ``nefc`` beside it is the bindings' ``nefc``."""
    pointer, count = _offset("mjData", "efc_pos"), _offset("mjData", "nefc")
    if pointer is None or count is None:
        return None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    found = data.nefc > 0
    found = found and ctypes.c_void_p.from_address(data._address + pointer).value == (
        data.efc_pos.ctypes.data
    )
    found = found and ctypes.c_int.from_address(data._address + count).value == data.nefc
    return pointer if found else None

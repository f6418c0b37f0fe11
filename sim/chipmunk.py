"""Chipmunk's C functions called from numba kernels, by address.

`ContactSolver.step` drives each contact robot through about eighteen Chipmunk calls. Through
cffi every one costs a few hundred nanoseconds of Python, which made contacts a fifth of a
batched step (issue 16); from a numba kernel the same calls cost a few nanoseconds. The
functions are pymunk's own (`pymunk._chipmunk`, pinned in `uv.lock`); their addresses come from
its shared library and are passed to the kernel as data, so a cached kernel never holds a stale
address.

The calls are declared the way C compilers lower Chipmunk's prototypes on the 64-bit Unix and
ARM ABIs: a `cpVect` (two doubles) passed by value travels as two doubles and is returned as a
pair. `native_calls_ok` runs a few contact steps both ways once per process and allows the
native path only if every pose agrees bit for bit; anywhere else the cffi loop stays.
"""

from __future__ import annotations

import ctypes
import functools
import platform
import sys
from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from pymunk import _chipmunk

FUNCTIONS = (
    "cpSpaceStep",
    "cpSpaceAddShape",
    "cpSpaceRemoveShape",
    "cpBodySetPosition",
    "cpBodySetAngle",
    "cpBodySetVelocity",
    "cpBodySetAngularVelocity",
    "cpBodySetForce",
    "cpBodySetTorque",
    "cpBodyGetPosition",
    "cpBodyGetVelocity",
    "cpBodyGetAngle",
    "cpBodyGetAngularVelocity",
)
"""The Chipmunk functions a contact step calls, in the order of `addresses()`."""
(
    SPACE_STEP,
    SPACE_ADD_SHAPE,
    SPACE_REMOVE_SHAPE,
    SET_POSITION,
    SET_ANGLE,
    SET_VELOCITY,
    SET_ANGULAR_VELOCITY,
    SET_FORCE,
    SET_TORQUE,
    GET_POSITION,
    GET_VELOCITY,
    GET_ANGLE,
    GET_ANGULAR_VELOCITY,
) = range(len(FUNCTIONS))

_ABIS = {("Linux", "x86_64"), ("Linux", "aarch64"), ("Darwin", "x86_64"), ("Darwin", "arm64")}
"""Platforms whose C ABI passes and returns a struct of two doubles as two doubles."""


@functools.cache
def addresses() -> np.ndarray:
    """(len(FUNCTIONS),) uint64 addresses of the functions in pymunk's Chipmunk library, looked
    up once per process (read-only: every solver shares the array)."""
    lib = ctypes.CDLL(_chipmunk.__file__)
    fns = np.array(
        [ctypes.cast(getattr(lib, name), ctypes.c_void_p).value for name in FUNCTIONS],
        dtype=np.uint64,
    )
    fns.flags.writeable = False
    return fns


def pointer(cdata: Any) -> int:
    """The address of a cffi pointer (a pymunk Space's `_space`, a Body's `_body`, …)."""
    return int(_chipmunk.ffi.cast("uintptr_t", cdata))


def abi_supported() -> bool:
    return (platform.system(), platform.machine()) in _ABIS and sys.maxsize > 2**32


# --- calls by address (numba intrinsics) ---------------------------------------------------------

_VOID, _DOUBLE, _PTR = ir.VoidType(), ir.DoubleType(), ir.IntType(8).as_pointer()
_VECT = ir.LiteralStructType([_DOUBLE, _DOUBLE])


def _callee(builder: ir.IRBuilder, fn: ir.Value, ret: ir.Type, params: list[ir.Type]) -> ir.Value:
    return builder.inttoptr(fn, ir.FunctionType(ret, params).as_pointer())


def _call_pd(typingctx: Any, fn: Any, obj: Any, d: Any) -> Any:
    """void f(void *obj, double d) at address fn."""
    sig = types.void(types.uint64, types.uint64, types.float64)

    def codegen(context: Any, builder: ir.IRBuilder, signature: Any, args: Any) -> None:
        f = _callee(builder, args[0], _VOID, [_PTR, _DOUBLE])
        builder.call(f, [builder.inttoptr(args[1], _PTR), args[2]])
        return context.get_dummy_value()

    return sig, codegen


call_pd: Any = intrinsic(_call_pd)


def _call_pv(typingctx: Any, fn: Any, obj: Any, vx: Any, vy: Any) -> Any:
    """void f(void *obj, cpVect v) at address fn, v = (vx, vy)."""
    sig = types.void(types.uint64, types.uint64, types.float64, types.float64)

    def codegen(context: Any, builder: ir.IRBuilder, signature: Any, args: Any) -> None:
        f = _callee(builder, args[0], _VOID, [_PTR, _DOUBLE, _DOUBLE])
        builder.call(f, [builder.inttoptr(args[1], _PTR), args[2], args[3]])
        return context.get_dummy_value()

    return sig, codegen


call_pv: Any = intrinsic(_call_pv)


def _call_pp(typingctx: Any, fn: Any, obj: Any, other: Any) -> Any:
    """f(void *obj, void *other) at address fn, its result (if any) dropped."""
    sig = types.void(types.uint64, types.uint64, types.uint64)

    def codegen(context: Any, builder: ir.IRBuilder, signature: Any, args: Any) -> None:
        f = _callee(builder, args[0], _PTR, [_PTR, _PTR])
        builder.call(f, [builder.inttoptr(args[1], _PTR), builder.inttoptr(args[2], _PTR)])
        return context.get_dummy_value()

    return sig, codegen


call_pp: Any = intrinsic(_call_pp)


def _get_d(typingctx: Any, fn: Any, obj: Any) -> Any:
    """double f(void *obj) at address fn."""
    sig = types.float64(types.uint64, types.uint64)

    def codegen(context: Any, builder: ir.IRBuilder, signature: Any, args: Any) -> ir.Value:
        f = _callee(builder, args[0], _DOUBLE, [_PTR])
        return builder.call(f, [builder.inttoptr(args[1], _PTR)])

    return sig, codegen


get_d: Any = intrinsic(_get_d)


def _get_v(typingctx: Any, fn: Any, obj: Any) -> Any:
    """cpVect f(void *obj) at address fn, as (x, y)."""
    ret = types.UniTuple(types.float64, 2)
    sig = ret(types.uint64, types.uint64)

    def codegen(context: Any, builder: ir.IRBuilder, signature: Any, args: Any) -> ir.Value:
        f = _callee(builder, args[0], _VECT, [_PTR])
        v = builder.call(f, [builder.inttoptr(args[1], _PTR)])
        parts = [builder.extract_value(v, 0), builder.extract_value(v, 1)]
        return context.make_tuple(builder, ret, parts)

    return sig, codegen


get_v: Any = intrinsic(_get_v)


@njit(cache=True)
def contact_kernel(
    fns: np.ndarray,
    idx: np.ndarray,
    spaces: np.ndarray,
    bodies: np.ndarray,
    shapes: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    a: np.ndarray,
    target: np.ndarray,
    dirty: np.ndarray,
    m: float,
    inertia: float,
    h: float,
    substeps: int,
) -> None:
    """`ContactSolver.step`'s loop with the same Chipmunk calls and the same values, in order
    (see there for what each call does)."""
    for j in range(idx.shape[0]):
        i = idx[j]
        space, body = spaces[i], bodies[i]
        if dirty[i]:
            call_pp(fns[SPACE_REMOVE_SHAPE], space, shapes[i])
            call_pp(fns[SPACE_ADD_SHAPE], space, shapes[i])
        call_pv(fns[SET_POSITION], body, x[i], y[i])
        call_pd(fns[SET_ANGLE], body, -a[i])
        call_pv(fns[SET_VELOCITY], body, 0.0, 0.0)
        call_pd(fns[SET_ANGULAR_VELOCITY], body, 0.0)
        vx_t, vy_t, w_t = target[i, 0], target[i, 1], -target[i, 2]
        call_pv(fns[SET_FORCE], body, m * vx_t / h, m * vy_t / h)
        call_pd(fns[SET_TORQUE], body, inertia * w_t / h)
        call_pd(fns[SPACE_STEP], space, h)
        for _ in range(substeps - 1):
            vx, vy = get_v(fns[GET_VELOCITY], body)
            call_pv(fns[SET_FORCE], body, m * (vx_t - vx) / h, m * (vy_t - vy) / h)
            w = get_d(fns[GET_ANGULAR_VELOCITY], body)
            call_pd(fns[SET_TORQUE], body, inertia * (w_t - w) / h)
            call_pd(fns[SPACE_STEP], space, h)
        call_pd(fns[SPACE_STEP], space, h)
        x[i], y[i] = get_v(fns[GET_POSITION], body)
        a[i] = -get_d(fns[GET_ANGLE], body)
        dirty[i] = True

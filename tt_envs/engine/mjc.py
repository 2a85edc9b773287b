"""MuJoCo's C functions, called by address from compiled code and from plain Python alike.

The compiled step runs ``mj_step1``/``mj_step2``/``mj_applyFT``/``mj_jacSite`` on the ``mjModel``/
``mjData`` the Python bindings hold. Their addresses travel in the ``MjState`` record
(``fn_step1``, ...; see :func:`addresses`) instead of being baked into the machine code as ctypes
globals: code with a process's addresses in it cannot be cached on disk, code that takes them as
arguments can (``tt_envs.jit``).

Each function here is a plain Python function (ctypes; what the Python reference loop runs) with a
numba overload (a direct call through the address; what the compiled step runs), so a kernel that
calls one is written once for both loops. Pointers are 64-bit integers on both sides.
"""

from __future__ import annotations

import ctypes
import glob
import os
from typing import Any, NamedTuple

import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

__all__ = ["MjFunctions", "addresses", "call_void", "mj_apply_ft", "mj_jac_site", "mj_solve_m", "mj_step1",
           "mj_step2"]


def _libmujoco() -> ctypes.CDLL:
    """The libmujoco the bindings already loaded (same file, so the same handle and globals)."""
    folder = os.path.dirname(mujoco.__file__)
    candidates = [path for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")
                  for path in sorted(glob.glob(os.path.join(folder, pattern)))]
    if not candidates:
        raise ImportError(f"libmujoco not found next to the mujoco package in {folder}")
    return ctypes.CDLL(candidates[0])


_lib = _libmujoco()
_I64, _I32 = ctypes.c_int64, ctypes.c_int
_step1 = ctypes.CFUNCTYPE(None, _I64, _I64)(("mj_step1", _lib))
_step2 = ctypes.CFUNCTYPE(None, _I64, _I64)(("mj_step2", _lib))
# mj_applyFT(m, d, force[3], torque[3], point[3], body, qfrc_target)
_apply_ft = ctypes.CFUNCTYPE(None, _I64, _I64, _I64, _I64, _I64, _I32, _I64)(("mj_applyFT", _lib))
# mj_jacSite(m, d, jacp, jacr, site)
_jac_site = ctypes.CFUNCTYPE(None, _I64, _I64, _I64, _I64, _I32)(("mj_jacSite", _lib))
# mj_solveM(m, d, x, y, n): x = M^-1 y for n vectors, with the factorisation mj_step1 made
_solve_m = ctypes.CFUNCTYPE(None, _I64, _I64, _I64, _I64, _I32)(("mj_solveM", _lib))


class MjFunctions(NamedTuple):
    """Addresses of the C functions the step calls (this process's libmujoco)."""

    step1: int
    step2: int
    apply_ft: int
    jac_site: int
    solve_m: int


def addresses() -> MjFunctions:
    """This process's addresses of ``mj_step1``, ``mj_step2``, ``mj_applyFT``, ``mj_jacSite`` and ``mj_solveM``."""
    def at(fn: Any) -> int:
        return ctypes.cast(fn, ctypes.c_void_p).value

    return MjFunctions(step1=at(_step1), step2=at(_step2), apply_ft=at(_apply_ft), jac_site=at(_jac_site),
                        solve_m=at(_solve_m))


@intrinsic
def call_void(typingctx: Any, fn: Any, args: Any) -> Any:
    """Call the C function at address ``fn`` (an int64) with the integers in the tuple ``args``, each passed
    as its own width; returns nothing."""
    if not isinstance(fn, types.Integer) or not isinstance(args, types.BaseTuple):
        return None
    if not all(isinstance(t, types.Integer) for t in args.types):
        return None
    sig = types.void(fn, args)

    def codegen(context: Any, builder: Any, signature: Any, llargs: Any) -> Any:
        address, packed = llargs
        arg_types = signature.args[1].types
        values = [builder.extract_value(packed, i) for i in range(len(arg_types))]
        fnty = ir.FunctionType(ir.VoidType(), [context.get_value_type(t) for t in arg_types])
        builder.call(builder.inttoptr(address, fnty.as_pointer()), values)
        return context.get_dummy_value()

    return sig, codegen


def mj_step1(mj: Any) -> None:
    """``mj_step1(m, d)`` on the record's model and data."""
    _step1(mj.m, mj.d)


def mj_step2(mj: Any) -> None:
    """``mj_step2(m, d)``."""
    _step2(mj.m, mj.d)


def mj_apply_ft(mj: Any, force: np.ndarray, torque: np.ndarray, point: np.ndarray, body: int,
                qfrc: np.ndarray) -> None:
    """``mj_applyFT``: add the wrench (``force``, ``torque``) acting at ``point`` on ``body`` to ``qfrc``."""
    _apply_ft(mj.m, mj.d, force.ctypes.data, torque.ctypes.data, point.ctypes.data, body, qfrc.ctypes.data)


def mj_jac_site(mj: Any, jacp: np.ndarray, jacr: np.ndarray, site: int) -> None:
    """``mj_jacSite``: the site's translational and rotational Jacobians into ``jacp``, ``jacr`` (3 x nv)."""
    _jac_site(mj.m, mj.d, jacp.ctypes.data, jacr.ctypes.data, site)


def mj_solve_m(mj: Any, x: np.ndarray, y: np.ndarray, n: int) -> None:
    """``mj_solveM``: ``x = M^-1 y`` for the ``n`` rows of ``y`` (each ``nv`` long), with the factorisation of
    ``M`` that ``mj_step1`` (``mj_forward``) left in ``mjData``."""
    _solve_m(mj.m, mj.d, x.ctypes.data, y.ctypes.data, n)


@overload(mj_step1)
def _mj_step1(mj):  # noqa: ANN001, ANN202 (numba matches these names against the impl)
    return lambda mj: call_void(mj.fn.step1, (mj.m, mj.d))


@overload(mj_step2)
def _mj_step2(mj):  # noqa: ANN001, ANN202
    return lambda mj: call_void(mj.fn.step2, (mj.m, mj.d))


@overload(mj_apply_ft)
def _mj_apply_ft(mj, force, torque, point, body, qfrc):  # noqa: ANN001, ANN202
    def impl(mj, force, torque, point, body, qfrc):  # noqa: ANN001, ANN202
        call_void(mj.fn.apply_ft, (mj.m, mj.d, force.ctypes.data, torque.ctypes.data, point.ctypes.data,
                                    np.int32(body), qfrc.ctypes.data))
    return impl


@overload(mj_jac_site)
def _mj_jac_site(mj, jacp, jacr, site):  # noqa: ANN001, ANN202
    def impl(mj, jacp, jacr, site):  # noqa: ANN001, ANN202
        call_void(mj.fn.jac_site, (mj.m, mj.d, jacp.ctypes.data, jacr.ctypes.data, np.int32(site)))
    return impl


@overload(mj_solve_m)
def _mj_solve_m(mj, x, y, n):  # noqa: ANN001, ANN202
    def impl(mj, x, y, n):  # noqa: ANN001, ANN202
        call_void(mj.fn.solve_m, (mj.m, mj.d, x.ctypes.data, y.ctypes.data, np.int32(n)))
    return impl

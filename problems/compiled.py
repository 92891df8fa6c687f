"""What the compiled kernels are built on: numba with its on-disk cache, state packed into two
flat buffers, views of Pinocchio's own arrays, and SO(3) exp/log as Pinocchio computes them.

Why packed buffers: a numba call from Python costs about 0.3 us plus about 70 ns for every
array argument it unboxes, and an iteration of the spring methods is only a few
microseconds. So every kernel takes its state as a few flat buffers, one of float64 and
one of int64 per owner, holding named segments (:class:`Packed`); the kernel reads a
segment with :func:`fseg` / :func:`iseg` (no allocation, no copy).

The numba cache: compiled kernels are cached on disk in ``$NUMBA_CACHE_DIR``, which is set
here, before numba is imported, to ``<user cache dir>/ikbench/numba`` unless the user has
set it. The first call of a kernel ever compiles it (cold); later processes load it
(warm). Figures: the README's "Timing benchmarks and speed".
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from platformdirs import user_cache_dir

NUMBA_CACHE_ENV = "NUMBA_CACHE_DIR"


def numba_cache_dir() -> Path:
    """Where compiled kernels are cached: ``$NUMBA_CACHE_DIR`` or the user cache directory."""
    return Path(os.environ.get(NUMBA_CACHE_ENV) or Path(user_cache_dir("ikbench")) / "numba")


os.environ.setdefault(NUMBA_CACHE_ENV, str(numba_cache_dir()))

import numba  # noqa: E402  (after NUMBA_CACHE_DIR is set)
from numba import types  # noqa: E402
from numba.extending import intrinsic  # noqa: E402

EPS = float(np.finfo(float).eps)
# TaylorSeriesExpansion<double>::precision<degree>() of Pinocchio: eps ** (1 / (degree + 1))
_PRECISION_2 = EPS ** (1.0 / 3.0)
_PRECISION_3 = EPS ** (1.0 / 4.0)


def jit(function):
    """``numba.njit`` with the on-disk cache; arguments are typed at the first call."""
    return numba.njit(cache=True)(function)


def inline(function):
    """A small compiled helper inlined into the kernels that call it."""
    return numba.njit(cache=True, inline="always")(function)


class Packed:
    """Named segments of one float64 and one int64 buffer, for a kernel's arguments.

    The int buffer starts with a header of two entries per slot (offset, size), so slot s
    of either buffer is ``buffer[header[2 s] : header[2 s] + header[2 s + 1]]``. Slots are
    small integer constants of the module that defines the layout.

    Args:
        n_slots: Number of slots of the layout (slots are 0 ... n_slots - 1).
        segments: (slot, array) pairs; float arrays go into the float buffer, integer and
            boolean arrays into the int buffer. Shapes are kept for :meth:`view`.
    """

    def __init__(self, n_slots: int, segments: Iterable[tuple[int, np.ndarray]]) -> None:
        parts = [(slot, np.asarray(values)) for slot, values in segments]
        header = np.zeros(2 * n_slots, dtype=np.int64)
        self._shapes: dict[int, tuple[tuple[int, ...], bool]] = {}
        sizes = {True: 0, False: len(header)}
        for slot, values in parts:
            is_float = values.dtype.kind == "f"
            header[2 * slot : 2 * slot + 2] = sizes[is_float], values.size
            sizes[is_float] += values.size
            self._shapes[slot] = (values.shape, is_float)
        self.floats = np.zeros(sizes[True])
        self.ints = np.zeros(sizes[False], dtype=np.int64)
        self.ints[: len(header)] = header
        for slot, values in parts:
            self.view(slot)[...] = values

    def copy(self) -> Packed:
        """The same layout with copies of both buffers."""
        packed = object.__new__(Packed)
        packed._shapes = self._shapes
        packed.floats, packed.ints = self.floats.copy(), self.ints.copy()
        return packed

    def view(self, slot: int) -> np.ndarray:
        """The segment of ``slot`` as an array of its original shape (a view, not a copy)."""
        shape, is_float = self._shapes[slot]
        start, size = self.ints[2 * slot], self.ints[2 * slot + 1]
        buffer = self.floats if is_float else self.ints
        return buffer[start : start + size].reshape(shape)


@inline
def fseg(floats, ints, slot):
    """Segment ``slot`` of a float buffer (1-D view)."""
    start = ints[2 * slot]
    return floats[start : start + ints[2 * slot + 1]]


@inline
def iseg(ints, slot):
    """Segment ``slot`` of an int buffer (1-D view)."""
    start = ints[2 * slot]
    return ints[start : start + ints[2 * slot + 1]]


@intrinsic
def _as_pointer(typingctx, address):
    """An int64 address as a float64 pointer (for :func:`numba.carray`)."""
    signature = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, sig, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return signature, codegen


@inline
def memory(address, size):
    """The ``size`` float64 values at ``address`` as a 1-D array (memory owned elsewhere)."""
    return numba.carray(_as_pointer(address), (size,))


def address(array: np.ndarray) -> int:
    """Address of an array's first element."""
    return int(array.__array_interface__["data"][0])


def pinocchio_views(data, joints: Iterable[int]) -> tuple[int, int]:
    """Addresses of Pinocchio's ``data.J`` (6 x nv, column-major) and ``data.oMi``.

    ``data.oMi`` is a contiguous vector of SE3 placements, 12 doubles each (the rotation
    column-major, then the translation); this is checked here for the ``joints`` a kernel
    will read, at ``oMi + 12 j``. The addresses stay valid for the life of ``data`` (its
    arrays are allocated once, in ``model.createData()``).

    Raises:
        RuntimeError: Pinocchio's data does not have that layout (another version).
    """
    jacobian = data.J
    placements = data.oMi
    base = address(placements[0].rotation)
    for j in joints:
        placement = placements[j]
        if (
            address(placement.rotation) != base + 96 * j
            or address(placement.translation) != base + 96 * j + 72
        ):
            raise RuntimeError("Pinocchio's data.oMi is not a contiguous array of SE3")
    if not jacobian.flags.f_contiguous or jacobian.shape[0] != 6:
        raise RuntimeError("Pinocchio's data.J is not a 6 x nv column-major array")
    return address(jacobian), base


def ctypes_view(addr: int, size: int) -> np.ndarray:
    """``size`` float64 values at ``addr`` as a NumPy array (for tests and checks)."""
    return np.ctypeslib.as_array((ctypes.c_double * size).from_address(addr))


@inline
def matmul3(a, b, out):
    """out = a b for row-major 3 x 3 matrices stored as 9 values (out distinct from a, b)."""
    for r in range(3):
        for c in range(3):
            out[3 * r + c] = a[3 * r] * b[c] + a[3 * r + 1] * b[3 + c] + a[3 * r + 2] * b[6 + c]


@inline
def matmul3_transposed(a, b, out):
    """out = a b^T for row-major 3 x 3 matrices stored as 9 values."""
    for r in range(3):
        for c in range(3):
            out[3 * r + c] = (
                a[3 * r] * b[3 * c] + a[3 * r + 1] * b[3 * c + 1] + a[3 * r + 2] * b[3 * c + 2]
            )


@inline
def _theta_axis(i0, val, R, axis):
    """Pinocchio's ``compute_theta_axis<i0>`` (log3 near pi); R row-major; returns theta."""
    i1 = (i0 + 1) % 3
    i2 = (i0 + 2) % 3
    sign = 1.0 if R[3 * i2 + i1] >= R[3 * i1 + i2] else -1.0
    s = np.sqrt(val + EPS + EPS * EPS) * sign
    axis[i0] = s / 2.0
    axis[i1] = 1.0 / (2.0 * s) * (R[3 * i1 + i0] + R[3 * i0 + i1])
    axis[i2] = 1.0 / (2.0 * s) * (R[3 * i2 + i0] + R[3 * i0 + i2])
    w = 1.0 / (2.0 * s) * (R[3 * i2 + i1] - R[3 * i1 + i2])
    norm = np.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    for k in range(3):
        axis[k] /= norm
    return 2.0 * np.arctan2(norm, w)


@inline
def _renormalized(rotation, R):
    """Pinocchio's ``renormalize_rotation_matrix`` (by columns), row-major 9 values."""
    c0 = np.sqrt(rotation[0] * rotation[0] + rotation[3] * rotation[3] + rotation[6] * rotation[6])
    c1 = np.sqrt(rotation[1] * rotation[1] + rotation[4] * rotation[4] + rotation[7] * rotation[7])
    a0, a1, a2 = rotation[0] / c0, rotation[3] / c0, rotation[6] / c0
    b0, b1, b2 = rotation[1] / c1, rotation[4] / c1, rotation[7] / c1
    z0, z1, z2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    R[0], R[3], R[6] = b1 * z2 - b2 * z1, b2 * z0 - b0 * z2, b0 * z1 - b1 * z0
    R[1], R[4], R[7] = b0, b1, b2
    R[2], R[5], R[8] = z0, z1, z2


@jit
def log3(rotation, out, work):
    """The angle-axis vector of a rotation (row-major 9 values), as ``pin.log3`` computes it.

    Pinocchio 4's ``log3_impl``: the matrix is re-orthonormalised, theta = acos((tr - 1) / 2)
    with its series near 0 and pi, and the near-pi branch from the largest diagonal entry.
    Writes 3 values (rad) into ``out``; ``work`` holds at least 12 scratch values.
    """
    R = work[0:9]
    _renormalized(rotation, R)
    tr = R[0] + R[4] + R[8]
    cos_value = (tr - 1.0) / 2.0
    if cos_value < -1.0 + _PRECISION_2:  # near pi: the axis of the largest 2 R_ii - tr + 1
        v0, v1, v2 = 2.0 * R[0] - tr + 1.0, 2.0 * R[4] - tr + 1.0, 2.0 * R[8] - tr + 1.0
        if v0 >= v1:
            pick, val = (0, v0) if v0 >= v2 else (2, v2)
        else:
            pick, val = (1, v1) if v1 >= v2 else (2, v2)
        axis = work[9:12]
        theta = _theta_axis(pick, val, R, axis)
        for k in range(3):
            out[k] = theta * axis[k]
        return
    acos_expansion = np.sqrt(2.0 * (1.0 - cos_value) + EPS * EPS)
    if tr <= 3.0 - _PRECISION_2:
        if tr >= -1.0 + _PRECISION_2:
            theta = np.arccos(cos_value)
        else:
            theta = np.pi - acos_expansion
    else:
        theta = acos_expansion
    u0 = 0.5 * (R[7] - R[5])
    u1 = 0.5 * (R[2] - R[6])
    u2 = 0.5 * (R[3] - R[1])
    squared = u0 * u0 + u1 * u1 + u2 * u2
    if theta >= _PRECISION_2:
        t = theta / np.sin(theta)
    else:
        t = 1.0 + squared / 6.0 + squared * squared * 3.0 / 40.0
    out[0], out[1], out[2] = t * u0, t * u1, t * u2


@jit
def exp3(v, out):
    """The rotation (row-major 9 values into ``out``) of an angle-axis vector v (rad), as
    ``pin.exp3`` computes it (Rodrigues' formula with its series near 0)."""
    t2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + EPS * EPS
    t = np.sqrt(t2)
    st, ct = np.sin(t), np.cos(t)
    if t > _PRECISION_3:
        alpha_vxvx, alpha_vx = (1.0 - ct) / t2, st / t
    else:
        alpha_vxvx, alpha_vx = 0.5 - t2 / 24.0, 1.0 - t2 / 6.0
        ct = 1.0 - t2 / 2.0
    for r in range(3):
        for c in range(3):
            out[3 * r + c] = alpha_vxvx * v[r] * v[c]
    out[1] -= alpha_vx * v[2]
    out[3] += alpha_vx * v[2]
    out[2] += alpha_vx * v[1]
    out[6] -= alpha_vx * v[1]
    out[5] -= alpha_vx * v[0]
    out[7] += alpha_vx * v[0]
    out[0] += ct
    out[4] += ct
    out[8] += ct

"""Batched forward kinematics and point Jacobians of a :class:`~fieldplan.robot.model.RobotModel`.

:class:`Kinematics` compiles the kinematic tree into flat arrays, indexed by
link (the order of ``RobotModel.link_names``):

=============  ===============  ==================================================
``order``      (L,) int64       links in topological order (parents first)
``parent``     (L,) int64       parent link index, ``-1`` for the root
``T_origin``   (L, 4, 4) f8     joint origin: parent frame -> joint frame at q = 0
``axis``       (L, 3) f8        unit joint axis in the joint (= child link) frame
``jtype``      (L,) int64       :data:`JOINT_FIXED`, :data:`JOINT_REVOLUTE`, :data:`JOINT_PRISMATIC`
``qidx``       (L,) int64       index into ``q`` of the (leader) joint, ``-1`` if fixed
``mult``       (L,) f8          joint value = ``mult * q[qidx] + offset`` (mimic)
``offset``     (L,) f8
=============  ===============  ==================================================

The root link has ``jtype == JOINT_FIXED`` and ``T_origin == I``. Continuous
joints are revolute joints without limits. Mimic followers (also chains of
them) are resolved to their actuated leader at compile time.

The compiled kernels (:func:`fk_single`, :func:`fk_kernel`,
:func:`fk_kernel_parallel`, :func:`point_jacobians_kernel`, ...) take these
arrays in the order of :attr:`Kinematics.arrays` and can be called from other
``numba`` code.
"""

from __future__ import annotations

import platform
from collections.abc import Mapping
from typing import NamedTuple

import numba
import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic

from ..errors import ConfigurationError, ParameterError, ShapeError, URDFValidationError
from .model import JointType, RobotModel

__all__ = [
    "CHUNK",
    "JOINT_FIXED",
    "JOINT_PRISMATIC",
    "JOINT_REVOLUTE",
    "Kinematics",
    "KinematicsArrays",
    "UnknownLinkError",
    "fk_kernel",
    "fk_kernel_parallel",
    "fk_single",
    "joint_rotation",
    "point_jacobians_kernel",
    "point_jacobians_kernel_parallel",
    "point_jacobians_single",
    "sincos",
    "sincos_poly",
]

JOINT_FIXED = 0
JOINT_REVOLUTE = 1  # revolute and continuous
JOINT_PRISMATIC = 2

#: Batches at least this large use the parallel kernels when ``parallel=None``.
PARALLEL_THRESHOLD = 4096


class UnknownLinkError(ConfigurationError, KeyError):
    """A link name or index that the robot does not have (the message lists the valid links)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class KinematicsArrays(NamedTuple):
    """The compiled tree, in kernel argument order (see module docstring)."""

    order: np.ndarray
    parent: np.ndarray
    T_origin: np.ndarray
    axis: np.ndarray
    jtype: np.ndarray
    qidx: np.ndarray
    mult: np.ndarray
    offset: np.ndarray


# --------------------------------------------------------------------------- kernels

# Only FMA contraction: keeps IEEE semantics (the Cody-Waite reduction must not be reassociated).
_FM = {"contract"}
_PIO2_HI = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_LO = 6.07710050650619224932e-11  # pi/2 - _PIO2_HI
_TWO_OVER_PI = 6.36619772367581382433e-01
_SINCOS_MAX = 1.0e6  # |x| beyond this uses libm (keeps n * _PIO2_HI exact)
#: Configurations per chunk of the batched kernels (trig is evaluated chunk-wise, vectorised).
CHUNK = 256
#: Batched FK outputs (``out=``) larger than this [bytes], i.e. past the per-core L2, are
#: written with non-temporal stores: ~2x the memory bandwidth of ordinary stores, but the
#: result is not left in the caches.
STREAM_BYTES = 4 << 20
_X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (llvm.fma), float64.

    Spelled out where FMA contraction could pick either product of a sum, and
    so round differently depending on the caller (e.g. :func:`fk_single` vs
    :func:`fk_kernel`).
    """
    if not all(isinstance(t, types.Float) for t in (a, b, c)):
        return None
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@intrinsic
def _stream_row(typingctx, a, i, r, x0, x1, x2, x3):
    """``a[i, r, :4] = x0..x3`` with non-temporal stores (bypass the caches); ``a`` float64 3-D.

    The row must be contiguous and 16-byte aligned. Only for data not read back
    soon; call :func:`_store_fence` before other threads read it.
    """
    if not (isinstance(a, types.Array) and a.ndim == 3 and a.dtype == types.float64):
        return None
    f8 = types.float64
    sig = types.void(a, types.intp, types.intp, f8, f8, f8, f8)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        shape = cgutils.unpack_tuple(builder, ary.shape)
        strides = cgutils.unpack_tuple(builder, ary.strides)
        zero = context.get_constant(types.intp, 0)
        inds = [args[1], args[2], zero]
        ptr = cgutils.get_item_pointer2(context, builder, ary.data, shape, strides, a.layout, inds)
        vec_t = ir.VectorType(ir.DoubleType(), 4)
        vec = ir.Constant(vec_t, ir.Undefined)
        for k in range(4):
            vec = builder.insert_element(vec, args[3 + k], ir.IntType(32)(k))
        store = builder.store(vec, builder.bitcast(ptr, vec_t.as_pointer()), align=16)
        store.set_metadata("nontemporal", builder.module.add_metadata([ir.IntType(32)(1)]))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _store_fence(typingctx):
    """Store fence after :func:`_stream_row` writes (``sfence`` on x86, else a full fence)."""

    def codegen(context, builder, signature, args):
        if _X86:
            fnty = ir.FunctionType(ir.VoidType(), [])
            builder.call(cgutils.get_or_insert_function(builder.module, fnty, "llvm.x86.sse.sfence"), [])
        else:
            builder.fence("seq_cst")
        return context.get_dummy_value()

    return types.void(), codegen


@njit(cache=True, nogil=True, fastmath=_FM, inline="always")
def sincos_poly(x):
    """(sin x, cos x) to ~1 ulp for |x| < 1e6, branch-free (SIMD-vectorisable)."""
    n = np.floor(x * _TWO_OVER_PI + 0.5)
    r = (x - n * _PIO2_HI) - n * _PIO2_LO  # r in [-pi/4, pi/4]
    z = r * r
    # Taylor series; truncation < 5e-17 on [-pi/4, pi/4]
    s = r + r * z * (
        -1.0 / 6.0
        + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 + z * (1.0 / 362880.0 + z * (-1.0 / 39916800.0
        + z * (1.0 / 6227020800.0 + z * (-1.0 / 1307674368000.0 + z * (1.0 / 355687428096000.0)))))))
    )
    c = 1.0 - 0.5 * z + z * z * (
        1.0 / 24.0
        + z * (-1.0 / 720.0 + z * (1.0 / 40320.0 + z * (-1.0 / 3628800.0 + z * (1.0 / 479001600.0
        + z * (-1.0 / 87178291200.0 + z * (1.0 / 20922789888000.0))))))
    )
    # quadrant 0..3 kept in float64 (no float -> int conversion, so chunk loops vectorise)
    q = n - 4.0 * np.floor(n * 0.25)
    odd = (q == 1.0) | (q == 3.0)
    ss = c if odd else s
    cc = s if odd else c
    ss = -ss if q >= 2.0 else ss
    cc = -cc if (q == 1.0) | (q == 2.0) else cc
    return ss, cc


@njit(cache=True, nogil=True, fastmath=_FM, inline="always")
def sincos(x):
    """(sin x, cos x) for any finite x: :func:`sincos_poly`, libm for huge |x|."""
    if abs(x) < _SINCOS_MAX:
        return sincos_poly(x)
    return np.sin(x), np.cos(x)


@njit(cache=True, nogil=True, fastmath=_FM, inline="always")
def joint_rotation(o00, o01, o02, o10, o11, o12, o20, o21, o22, ax, ay, az, c, s):
    """Rotation block of ``T_origin @ R(axis, angle)``, 9 values row-major.

    ``o..``: the origin's rotation block; ``(ax, ay, az)``: unit axis; ``c``,
    ``s``: cos and sin of the angle. An axis of exactly (0, 0, +-1), as in most
    URDFs, only mixes columns 0 and 1; any other axis goes through Rodrigues.
    """
    if ax == 0.0 and ay == 0.0:
        s = az * s
        return (
            _fma(o00, c, o01 * s), _fma(o01, c, -(o00 * s)), o02,
            _fma(o10, c, o11 * s), _fma(o11, c, -(o10 * s)), o12,
            _fma(o20, c, o21 * s), _fma(o21, c, -(o20 * s)), o22,
        )
    t = 1.0 - c
    # Rodrigues: R = c I + s [a]x + (1 - c) a a^T
    r00 = t * ax * ax + c
    r01 = t * ax * ay - s * az
    r02 = t * ax * az + s * ay
    r10 = t * ax * ay + s * az
    r11 = t * ay * ay + c
    r12 = t * ay * az - s * ax
    r20 = t * ax * az - s * ay
    r21 = t * ay * az + s * ax
    r22 = t * az * az + c
    return (
        o00 * r00 + o01 * r10 + o02 * r20, o00 * r01 + o01 * r11 + o02 * r21, o00 * r02 + o01 * r12 + o02 * r22,
        o10 * r00 + o11 * r10 + o12 * r20, o10 * r01 + o11 * r11 + o12 * r21, o10 * r02 + o11 * r12 + o12 * r22,
        o20 * r00 + o21 * r10 + o22 * r20, o20 * r01 + o21 * r11 + o22 * r21, o20 * r02 + o21 * r12 + o22 * r22,
    )


#: Placeholder "no trig table": :func:`_fk_config` then evaluates sin/cos itself.
_NO_TABLE = np.empty((0, 0))


@njit(cache=True, nogil=True, fastmath=_FM, inline="always")
def _fk_config(q, C, S, j, order, parent, T_origin, axis, jtype, qidx, mult, offset, T, out, stream):
    """FK of one configuration into ``T`` (L, 4, 4).

    Revolute cos/sin come from ``C[i, j]``/``S[i, j]`` (per link ``i``), or are
    computed here when ``C`` is empty. With ``stream``, ``T`` is scratch (rows
    0..2 written, parents read back) and the poses go to ``out`` (L, 4, 4) with
    non-temporal stores. Inlined once per configuration: array arguments must
    not be passed per link (numba would refcount them each time).
    """
    for k in range(order.shape[0]):
        i = order[k]
        o00 = T_origin[i, 0, 0]
        o01 = T_origin[i, 0, 1]
        o02 = T_origin[i, 0, 2]
        o03 = T_origin[i, 0, 3]
        o10 = T_origin[i, 1, 0]
        o11 = T_origin[i, 1, 1]
        o12 = T_origin[i, 1, 2]
        o13 = T_origin[i, 1, 3]
        o20 = T_origin[i, 2, 0]
        o21 = T_origin[i, 2, 1]
        o22 = T_origin[i, 2, 2]
        o23 = T_origin[i, 2, 3]
        jt = jtype[i]
        if jt == JOINT_REVOLUTE:
            if C.shape[0] == 0:
                s, c = sincos(mult[i] * q[qidx[i]] + offset[i])
            else:
                c = C[i, j]
                s = S[i, j]
            ax = axis[i, 0]
            ay = axis[i, 1]
            az = axis[i, 2]
            l00, l01, l02, l10, l11, l12, l20, l21, l22 = joint_rotation(
                o00, o01, o02, o10, o11, o12, o20, o21, o22, ax, ay, az, c, s
            )
            l03 = o03
            l13 = o13
            l23 = o23
        elif jt == JOINT_PRISMATIC:
            v = mult[i] * q[qidx[i]] + offset[i]
            dx = axis[i, 0] * v
            dy = axis[i, 1] * v
            dz = axis[i, 2] * v
            l00 = o00
            l01 = o01
            l02 = o02
            l10 = o10
            l11 = o11
            l12 = o12
            l20 = o20
            l21 = o21
            l22 = o22
            l03 = o03 + o00 * dx + o01 * dy + o02 * dz
            l13 = o13 + o10 * dx + o11 * dy + o12 * dz
            l23 = o23 + o20 * dx + o21 * dy + o22 * dz
        else:
            l00 = o00
            l01 = o01
            l02 = o02
            l10 = o10
            l11 = o11
            l12 = o12
            l20 = o20
            l21 = o21
            l22 = o22
            l03 = o03
            l13 = o13
            l23 = o23
        p = parent[i]
        if p >= 0:
            for r in range(3):
                a0 = T[p, r, 0]
                a1 = T[p, r, 1]
                a2 = T[p, r, 2]
                a3 = T[p, r, 3]
                w0 = a0 * l00 + a1 * l10 + a2 * l20
                w1 = a0 * l01 + a1 * l11 + a2 * l21
                w2 = a0 * l02 + a1 * l12 + a2 * l22
                w3 = a0 * l03 + a1 * l13 + a2 * l23 + a3
                T[i, r, 0] = w0
                T[i, r, 1] = w1
                T[i, r, 2] = w2
                T[i, r, 3] = w3
                if stream:
                    _stream_row(out, i, r, w0, w1, w2, w3)
        else:
            T[i, 0, 0] = l00
            T[i, 0, 1] = l01
            T[i, 0, 2] = l02
            T[i, 0, 3] = l03
            T[i, 1, 0] = l10
            T[i, 1, 1] = l11
            T[i, 1, 2] = l12
            T[i, 1, 3] = l13
            T[i, 2, 0] = l20
            T[i, 2, 1] = l21
            T[i, 2, 2] = l22
            T[i, 2, 3] = l23
            if stream:
                _stream_row(out, i, 0, l00, l01, l02, l03)
                _stream_row(out, i, 1, l10, l11, l12, l13)
                _stream_row(out, i, 2, l20, l21, l22, l23)
        if stream:
            _stream_row(out, i, 3, 0.0, 0.0, 0.0, 1.0)
        else:
            T[i, 3, 0] = 0.0
            T[i, 3, 1] = 0.0
            T[i, 3, 2] = 0.0
            T[i, 3, 3] = 1.0


@njit(cache=True, nogil=True, fastmath=_FM)
def fk_single(q, order, parent, T_origin, axis, jtype, qidx, mult, offset, out):
    """World transforms of all links for one configuration.

    ``q``: (n_dof,) [rad | m], finite; ``out``: (L, 4, 4) float64, written in link order.
    No allocation: meant to be called from other compiled loops.
    """
    _fk_config(
        q, _NO_TABLE, _NO_TABLE, 0, order, parent, T_origin, axis, jtype, qidx, mult, offset, out, out, False
    )


@njit(cache=True, nogil=True, fastmath=_FM)
def trig_chunk(Qt, n0, n1, jtype, qidx, mult, offset, C, S):
    """Joint trig of configurations n0..n1, columns of ``Qt`` (n_dof, N), vectorised over them.

    Column ``n - n0`` of ``C``/``S`` (L, >= n1 - n0) gets cos/sin of each
    revolute link's joint angle, and ``S`` the joint value of each prismatic link.
    """
    for i in range(jtype.shape[0]):
        if jtype[i] == JOINT_REVOLUTE:
            qi = qidx[i]
            m = mult[i]
            o = offset[i]
            for n in range(n0, n1):
                s, c = sincos_poly(m * Qt[qi, n] + o)
                S[i, n - n0] = s
                C[i, n - n0] = c
            for n in range(n0, n1):  # rare: huge angles
                v = m * Qt[qi, n] + o
                if abs(v) >= _SINCOS_MAX:
                    S[i, n - n0] = np.sin(v)
                    C[i, n - n0] = np.cos(v)
        elif jtype[i] == JOINT_PRISMATIC:
            qi = qidx[i]
            m = mult[i]
            o = offset[i]
            for n in range(n0, n1):
                S[i, n - n0] = m * Qt[qi, n] + o


@njit(cache=True, nogil=True, fastmath=_FM)
def _fk_chunk(
    Q, n0, n1, order, parent, T_origin, axis, jtype, qidx, mult, offset, out, Qt, C, S, W, stream
):
    """FK of configurations n0..n1 (<= CHUNK); trig first, vectorised over configs.

    ``Qt`` (n_dof, CHUNK) scratch: the chunk of ``Q`` transposed, so that the
    trig loop reads each joint contiguously (and vectorises). With ``stream``,
    each configuration is computed in the (L, 4, 4) scratch ``W`` (cached: parent
    poses are read back) and streamed to ``out`` (non-temporal stores).
    """
    for n in range(n0, n1):
        for d in range(Q.shape[1]):
            Qt[d, n - n0] = Q[n, d]
    trig_chunk(Qt, 0, n1 - n0, jtype, qidx, mult, offset, C, S)
    for n in range(n0, n1):
        On = out[n]
        Tn = W if stream else On
        _fk_config(
            Q[n], C, S, n - n0, order, parent, T_origin, axis, jtype, qidx, mult, offset, Tn, On, stream
        )
    if stream:
        _store_fence()


@njit(cache=True, nogil=True)
def _use_stream(out):
    """Whether :func:`_fk_chunk` streams ``out`` (N, L, 4, 4) float64: larger than
    :data:`STREAM_BYTES`, with contiguous, 16-byte aligned rows."""
    st = out.strides
    aligned = (out.ctypes.data | st[0] | st[1] | st[2]) % 16 == 0
    return out.size * 8 > STREAM_BYTES and st[3] == 8 and aligned


@njit(cache=True, nogil=True, fastmath=_FM)
def _fk_serial(Q, order, parent, T_origin, axis, jtype, qidx, mult, offset, out, stream):
    """:func:`fk_kernel`; ``stream``: non-temporal stores (needs :func:`_use_stream`)."""
    L = order.shape[0]
    C = np.ones((L, CHUNK))
    S = np.zeros((L, CHUNK))
    N = Q.shape[0]
    Qt = np.empty((Q.shape[1], CHUNK))
    W = np.empty((L, 4, 4))
    for n0 in range(0, N, CHUNK):
        n1 = min(N, n0 + CHUNK)
        _fk_chunk(
            Q, n0, n1, order, parent, T_origin, axis, jtype, qidx, mult, offset, out, Qt, C, S, W, stream
        )


@njit(cache=True, nogil=True, fastmath=_FM, parallel=True)
def _fk_parallel(Q, order, parent, T_origin, axis, jtype, qidx, mult, offset, out, stream):
    """:func:`fk_kernel_parallel`; ``stream`` as in :func:`_fk_serial`."""
    L = order.shape[0]
    N = Q.shape[0]
    n_chunks = (N + CHUNK - 1) // CHUNK
    for b in prange(n_chunks):
        C = np.ones((L, CHUNK))
        S = np.zeros((L, CHUNK))
        Qt = np.empty((Q.shape[1], CHUNK))
        W = np.empty((L, 4, 4))
        n0 = b * CHUNK
        n1 = min(N, n0 + CHUNK)
        _fk_chunk(
            Q, n0, n1, order, parent, T_origin, axis, jtype, qidx, mult, offset, out, Qt, C, S, W, stream
        )


@njit(cache=True, nogil=True)
def fk_kernel(Q, order, parent, T_origin, axis, jtype, qidx, mult, offset, out):
    """Serial batched FK. ``Q``: (N, n_dof) C-contiguous, finite; ``out``: (N, L, 4, 4).

    An ``out`` larger than :data:`STREAM_BYTES` is written with non-temporal stores.
    """
    _fk_serial(Q, order, parent, T_origin, axis, jtype, qidx, mult, offset, out, _use_stream(out))


@njit(cache=True, nogil=True)
def fk_kernel_parallel(Q, order, parent, T_origin, axis, jtype, qidx, mult, offset, out):
    """Like :func:`fk_kernel`, chunks of configurations spread over numba threads (``prange``)."""
    _fk_parallel(Q, order, parent, T_origin, axis, jtype, qidx, mult, offset, out, _use_stream(out))


@njit(cache=True, nogil=True)
def point_jacobians_single(
    q, links, points, order, parent, T_origin, axis, jtype, qidx, mult, offset, T, pos, jac
):
    """Points and Jacobians for one configuration.

    ``q``: (n_dof,); ``links``: (K,) int64; ``points``: (K, 3) [m] in the link frames.
    Writes ``T`` (L, 4, 4) scratch = FK, ``pos`` (K, 3) world points [m] and
    ``jac`` (K, 3, n_dof) d pos / d q (world frame).
    """
    fk_single(q, order, parent, T_origin, axis, jtype, qidx, mult, offset, T)
    for k in range(links.shape[0]):
        lk = links[k]
        px = points[k, 0]
        py = points[k, 1]
        pz = points[k, 2]
        wx = T[lk, 0, 0] * px + T[lk, 0, 1] * py + T[lk, 0, 2] * pz + T[lk, 0, 3]
        wy = T[lk, 1, 0] * px + T[lk, 1, 1] * py + T[lk, 1, 2] * pz + T[lk, 1, 3]
        wz = T[lk, 2, 0] * px + T[lk, 2, 1] * py + T[lk, 2, 2] * pz + T[lk, 2, 3]
        pos[k, 0] = wx
        pos[k, 1] = wy
        pos[k, 2] = wz
        for r in range(3):
            for d in range(jac.shape[2]):
                jac[k, r, d] = 0.0
        j = lk
        while j >= 0:
            jt = jtype[j]
            if jt != JOINT_FIXED:
                # joint axis in world = R_world_child @ axis (the motion leaves the axis fixed)
                a0 = T[j, 0, 0] * axis[j, 0] + T[j, 0, 1] * axis[j, 1] + T[j, 0, 2] * axis[j, 2]
                a1 = T[j, 1, 0] * axis[j, 0] + T[j, 1, 1] * axis[j, 1] + T[j, 1, 2] * axis[j, 2]
                a2 = T[j, 2, 0] * axis[j, 0] + T[j, 2, 1] * axis[j, 1] + T[j, 2, 2] * axis[j, 2]
                m = mult[j]
                col = qidx[j]
                if jt == JOINT_REVOLUTE:
                    rx = wx - T[j, 0, 3]
                    ry = wy - T[j, 1, 3]
                    rz = wz - T[j, 2, 3]
                    jac[k, 0, col] += m * (a1 * rz - a2 * ry)
                    jac[k, 1, col] += m * (a2 * rx - a0 * rz)
                    jac[k, 2, col] += m * (a0 * ry - a1 * rx)
                else:
                    jac[k, 0, col] += m * a0
                    jac[k, 1, col] += m * a1
                    jac[k, 2, col] += m * a2
            j = parent[j]


@njit(cache=True, nogil=True)
def point_jacobians_kernel(
    Q, links, points, order, parent, T_origin, axis, jtype, qidx, mult, offset, pos, jac
):
    """Serial batch. ``Q``: (N, n_dof); ``links``: (K,) int64; ``points``: (1 | N, K, 3);
    ``pos``: (N, K, 3); ``jac``: (N, K, 3, n_dof)."""
    T = np.empty((order.shape[0], 4, 4))
    shared = points.shape[0] == 1
    for n in range(Q.shape[0]):
        pts = points[0] if shared else points[n]
        point_jacobians_single(
            Q[n], links, pts, order, parent, T_origin, axis, jtype, qidx, mult, offset,
            T, pos[n], jac[n],
        )


@njit(cache=True, nogil=True, parallel=True)
def point_jacobians_kernel_parallel(
    Q, links, points, order, parent, T_origin, axis, jtype, qidx, mult, offset, pos, jac
):
    """Like :func:`point_jacobians_kernel`, configurations spread over numba threads."""
    shared = points.shape[0] == 1
    for n in prange(Q.shape[0]):
        T = np.empty((order.shape[0], 4, 4))
        pts = points[0] if shared else points[n]
        point_jacobians_single(
            Q[n], links, pts, order, parent, T_origin, axis, jtype, qidx, mult, offset,
            T, pos[n], jac[n],
        )


# --------------------------------------------------------------------------- compile


def _compile(model: RobotModel):
    """Flatten the tree of ``model`` into :class:`KinematicsArrays` and the ancestor mask."""
    names = model.link_names
    index = model.link_index
    L = len(names)
    if len(index) != L:
        dup = sorted({n for n in names if names.count(n) > 1})
        raise URDFValidationError(f"robot {model.name!r}: duplicate link names {dup}")
    if model.root not in index:
        raise URDFValidationError(
            f"robot {model.name!r}: root link {model.root!r} is not one of its links {list(names)}"
        )
    actuated = {name: i for i, name in enumerate(model.actuated_joint_names)}
    joints = model.joint

    parent = np.full(L, -1, dtype=np.int64)
    T_origin = np.tile(np.eye(4), (L, 1, 1))
    axis = np.zeros((L, 3))
    jtype = np.full(L, JOINT_FIXED, dtype=np.int64)
    qidx = np.full(L, -1, dtype=np.int64)
    mult = np.ones(L)
    offset = np.zeros(L)
    children: list[list[int]] = [[] for _ in range(L)]
    has_parent = np.zeros(L, dtype=bool)

    for joint in model.joints:
        for end in (joint.parent, joint.child):
            if end not in index:
                raise URDFValidationError(
                    f"joint {joint.name!r} refers to unknown link {end!r}; links: {list(names)}"
                )
        c, p = index[joint.child], index[joint.parent]
        if has_parent[c]:
            raise URDFValidationError(f"link {joint.child!r} is the child of more than one joint")
        if joint.child == model.root:
            raise URDFValidationError(f"root link {model.root!r} is the child of joint {joint.name!r}")
        has_parent[c] = True
        parent[c] = p
        children[p].append(c)
        T_origin[c] = joint.origin.matrix()
        if joint.type is JointType.FIXED:
            continue
        a = np.asarray(joint.axis, dtype=float)
        norm = float(np.linalg.norm(a))
        if not np.isfinite(norm) or norm < 1e-12:
            raise URDFValidationError(f"joint {joint.name!r} has a zero or non-finite axis {joint.axis}")
        axis[c] = a / norm
        if joint.type is JointType.PRISMATIC:
            jtype[c] = JOINT_PRISMATIC
        else:
            jtype[c] = JOINT_REVOLUTE
        m, o, leader = 1.0, 0.0, joint
        seen = {joint.name}
        while leader.mimic is not None:  # resolve (chains of) mimic joints to an actuated leader
            name = leader.mimic.joint
            if name not in joints:
                raise URDFValidationError(
                    f"joint {leader.name!r} mimics unknown joint {name!r}; joints: {list(joints)}"
                )
            if name in seen:
                raise URDFValidationError(f"mimic joints form a cycle through {sorted(seen)}")
            seen.add(name)
            # q_this = m * q_leader_value + o, q_leader_value = mult' * q_next + off'
            o = m * leader.mimic.offset + o
            m = m * leader.mimic.multiplier
            leader = joints[name]
            if leader.type is JointType.FIXED:
                raise URDFValidationError(f"joint {joint.name!r} mimics fixed joint {name!r}")
        qidx[c] = actuated[leader.name]
        mult[c] = m
        offset[c] = o

    # topological order (iterative, parents first); every link must hang off the root
    root = index[model.root]
    order: list[int] = []
    stack = [root]
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(children[i]))
    if len(order) != L:
        missing = sorted(set(names) - {names[i] for i in order})
        raise URDFValidationError(f"links not connected to root {model.root!r}: {missing}")

    n_dof = model.n_dof
    mask = np.zeros((L, n_dof), dtype=bool)
    for i in order:
        if parent[i] >= 0:
            mask[i] = mask[parent[i]]
        if qidx[i] >= 0:
            mask[i, qidx[i]] = True

    arrays = KinematicsArrays(
        order=np.ascontiguousarray(order, dtype=np.int64),
        parent=parent,
        T_origin=np.ascontiguousarray(T_origin),
        axis=axis,
        jtype=jtype,
        qidx=qidx,
        mult=mult,
        offset=offset,
    )
    for a in arrays:
        a.setflags(write=False)
    mask.setflags(write=False)
    return arrays, mask


# --------------------------------------------------------------------------- public class


class Kinematics:
    """Batched forward kinematics of a :class:`RobotModel`.

    Configurations ``q`` are ``(n_dof,)`` or ``(..., n_dof)`` [rad | m] in
    ``model.actuated_joint_names`` order (lists/tuples accepted), or a dict
    joint name -> value (scalars or broadcastable arrays). Joint limits are
    **not** enforced here: any finite value is evaluated.
    """

    def __init__(self, model: RobotModel):
        self.model = model
        self.link_names: tuple[str, ...] = model.link_names
        self.joint_names: tuple[str, ...] = model.actuated_joint_names
        self.n_links = len(self.link_names)
        self.n_dof = model.n_dof
        self.arrays, self.ancestors_mask = _compile(model)
        a = self.arrays
        self.order, self.parent, self.T_origin, self.axis = a.order, a.parent, a.T_origin, a.axis
        self.jtype, self.qidx, self.mult, self.offset = a.jtype, a.qidx, a.mult, a.offset
        self._link_index = dict(model.link_index)
        self._joint_index = {n: i for i, n in enumerate(self.joint_names)}

    def __repr__(self) -> str:
        return f"Kinematics({self.model.name!r}, n_links={self.n_links}, n_dof={self.n_dof})"

    # ------------------------------------------------------------------ names

    def link_index(self, link) -> int:
        """Index into :attr:`link_names` of a link name (or a valid int index)."""
        if isinstance(link, (int, np.integer)) and not isinstance(link, bool):
            if 0 <= int(link) < self.n_links:
                return int(link)
            raise UnknownLinkError(
                f"link index {int(link)} out of range [0, {self.n_links}); links: {list(self.link_names)}"
            )
        try:
            return self._link_index[link]
        except (KeyError, TypeError):
            raise UnknownLinkError(
                f"unknown link {link!r} in robot {self.model.name!r}; valid links: {list(self.link_names)}"
            ) from None

    def link_indices(self, links) -> np.ndarray:
        """(K,) int64 indices of a sequence of link names/indices."""
        if isinstance(links, (str, int, np.integer)):
            links = [links]
        return np.array([self.link_index(x) for x in links], dtype=np.int64)

    # ------------------------------------------------------------------ input

    def as_configuration(self, q) -> np.ndarray:
        """Validated float64 array ``(..., n_dof)`` of ``q`` (array-like or dict name -> value): finite values."""
        q = self.as_array(q)
        if not np.isfinite(q).all():
            idx = tuple(int(i) for i in np.argwhere(~np.isfinite(q))[0])
            raise ConfigurationError(
                f"configuration value q[{', '.join(map(str, idx))}] = {q[idx]} "
                f"for joint {self.joint_names[idx[-1]]!r} is not finite"
            )
        return q

    def as_array(self, q) -> np.ndarray:
        """float64 array ``(..., n_dof)`` of ``q`` (array-like or dict name -> value), values not yet checked."""
        if isinstance(q, Mapping):
            q = self._from_dict(q)
        else:
            try:
                q = np.asarray(q, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ConfigurationError(f"configuration is not a numeric array: {exc}") from None
        if q.ndim == 0 or q.shape[-1] != self.n_dof:
            raise ConfigurationError(
                f"configuration has shape {q.shape}; expected (..., {self.n_dof}) "
                f"with joints {list(self.joint_names)}"
            )
        return q

    def _from_dict(self, q: Mapping) -> np.ndarray:
        unknown = [k for k in q if k not in self._joint_index]
        if unknown:
            raise ConfigurationError(
                f"unknown joint names {unknown}; valid actuated joints: {list(self.joint_names)}"
            )
        missing = [n for n in self.joint_names if n not in q]
        if missing:
            raise ConfigurationError(f"configuration is missing joints {missing}")
        try:
            values = [np.asarray(q[n], dtype=np.float64) for n in self.joint_names]
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(f"configuration value is not numeric: {exc}") from None
        if not values:
            return np.zeros(0)
        try:
            values = np.broadcast_arrays(*values)
        except ValueError:
            shapes = {n: v.shape for n, v in zip(self.joint_names, values)}
            raise ConfigurationError(f"joint value shapes do not broadcast: {shapes}") from None
        return np.stack(values, axis=-1)

    def _use_parallel(self, parallel, n: int) -> bool:
        if parallel is None:
            return n >= PARALLEL_THRESHOLD and numba.get_num_threads() > 1
        return bool(parallel)

    # ------------------------------------------------------------------ fk

    def fk(self, q, *, parallel: bool | None = None, out: np.ndarray | None = None) -> np.ndarray:
        """World transforms ``T_world_link`` of every link, (..., n_links, 4, 4) float64.

        Link axis in ``link_names`` order. ``parallel``: use the ``prange``
        kernel (``None``: when the batch has >= ``PARALLEL_THRESHOLD`` configs).
        ``out``: optional C-contiguous float64 buffer of the result shape, reused
        and returned (saves the allocation for repeated large batches); one larger
        than :data:`STREAM_BYTES` is written with non-temporal stores, past the caches.
        """
        q = self.as_configuration(q)
        lead = q.shape[:-1]
        N = int(np.prod(lead))
        Q = np.ascontiguousarray(q.reshape(N, self.n_dof))
        shape = lead + (self.n_links, 4, 4)
        if out is None:
            result = np.empty(shape)
        else:
            if (
                not isinstance(out, np.ndarray)
                or out.shape != shape
                or out.dtype != np.float64
                or not out.flags.c_contiguous
                or not out.flags.writeable
            ):
                got = (getattr(out, "shape", None), getattr(out, "dtype", type(out).__name__))
                raise ShapeError(f"out must be a writeable C-contiguous float64 array {shape}; got {got}")
            result = out
        out4 = result.reshape(N, self.n_links, 4, 4)
        # a fresh result is first touched here: the OS zeroes each new page into the
        # cache, where ordinary stores beat non-temporal ones
        stream = out is not None and _use_stream(out4)
        kernel = _fk_parallel if self._use_parallel(parallel, N) else _fk_serial
        kernel(Q, *self.arrays, out4, stream)
        return result

    def link_pose(self, q, link) -> np.ndarray:
        """``T_world_link`` of one link, (..., 4, 4)."""
        return self.fk(q)[..., self.link_index(link), :, :]

    # ------------------------------------------------------------------ jacobians

    def points_and_jacobians(self, q, links, points, *, parallel: bool | None = None):
        """World positions and Jacobians of K points fixed on links.

        ``links``: (K,) names or indices; ``points``: (K, 3) or (..., K, 3) [m] in
        the link frames, broadcast against the leading axes of ``q``.
        Returns ``pos`` (..., K, 3) [m] and ``jac`` (..., K, 3, n_dof) [m/rad | m/m],
        world frame, w.r.t. actuated ``q`` (mimic joints add ``multiplier *`` their
        column to the leader's).
        """
        q = self.as_configuration(q)
        idx = self.link_indices(links)
        K = idx.shape[0]
        try:
            P = np.asarray(points, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"points are not a numeric array: {exc}") from None
        if P.ndim < 2 or P.shape[-2:] != (K, 3):
            raise ShapeError(f"points have shape {P.shape}; expected (..., {K}, 3) for {K} links")
        if not np.isfinite(P).all():
            raise ParameterError("points contain NaN or inf")
        lead_q, lead_p = q.shape[:-1], P.shape[:-2]
        try:
            lead = np.broadcast_shapes(lead_q, lead_p)
        except ValueError:
            raise ShapeError(
                f"leading axes of q {q.shape} and points {P.shape} do not broadcast"
            ) from None
        N = int(np.prod(lead))
        # writable C arrays: a read-only input would compile another kernel signature
        Q = np.require(np.broadcast_to(q, lead + (self.n_dof,)).reshape(N, self.n_dof), np.float64, "CW")
        if lead_p == ():
            P = np.require(P[None], np.float64, "CW")
        else:
            P = np.require(np.broadcast_to(P, lead + (K, 3)).reshape(N, K, 3), np.float64, "CW")
        pos = np.empty((N, K, 3))
        jac = np.empty((N, K, 3, self.n_dof))
        parallel = self._use_parallel(parallel, N)
        kernel = point_jacobians_kernel_parallel if parallel else point_jacobians_kernel
        kernel(Q, idx, P, *self.arrays, pos, jac)
        return pos.reshape(lead + (K, 3)), jac.reshape(lead + (K, 3, self.n_dof))

    def point_jacobians(self, q, links, points, *, parallel: bool | None = None) -> np.ndarray:
        """Jacobians (..., K, 3, n_dof) of K points (K, 3) | (..., K, 3) [m] on ``links`` (K,)."""
        return self.points_and_jacobians(q, links, points, parallel=parallel)[1]

    def point_jacobian(self, q, link, point=(0.0, 0.0, 0.0), *, parallel: bool | None = None):
        """Jacobian (..., 3, n_dof) of a point (3,) | (..., 3) [m] fixed in ``link``'s frame."""
        try:
            P = np.asarray(point, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"point is not a numeric array: {exc}") from None
        if P.ndim < 1 or P.shape[-1] != 3:
            raise ShapeError(f"point has shape {P.shape}; expected (3,) or (..., 3)")
        jac = self.point_jacobians(q, [self.link_index(link)], P[..., None, :], parallel=parallel)
        return jac[..., 0, :, :]

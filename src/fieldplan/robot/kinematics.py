"""Batched forward kinematics and point Jacobians of a :class:`~fieldplan.robot.model.RobotModel`.

The model builds its :class:`Kinematics` (``RobotModel.kinematics``), so this
module does not import it: :class:`KinematicModel` names what it reads of one.

:class:`Kinematics` flattens the kinematic tree into arrays, indexed by link
(the order of ``RobotModel.link_names``), and hands them to the native core
(:class:`fieldplan._core.KinematicTree`):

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
them) are resolved to their actuated leader here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np

from .. import _core
from ..errors import ConfigurationError, ParameterError, ShapeError, URDFValidationError
from .parts import Joint, JointType

__all__ = [
    "JOINT_FIXED",
    "JOINT_PRISMATIC",
    "JOINT_REVOLUTE",
    "KinematicModel",
    "Kinematics",
    "UnknownLinkError",
]

JOINT_FIXED = _core.JointKind.FIXED.value
JOINT_REVOLUTE = _core.JointKind.REVOLUTE.value  # revolute and continuous
JOINT_PRISMATIC = _core.JointKind.PRISMATIC.value

#: Batches at least this large use all threads when ``parallel=None``.
PARALLEL_THRESHOLD = 4096
#: Outputs (``out=``) larger than this [bytes], i.e. past the per-core L2, are written with
#: non-temporal stores: about twice the memory bandwidth of ordinary stores, but the result is
#: not left in the caches. A fresh result is first touched by the FK, and the OS zeroes each new
#: page into the cache, where ordinary stores are faster.
STREAM_BYTES = 4 << 20


class KinematicModel(Protocol):
    """What :class:`Kinematics` reads of a robot: a :class:`~fieldplan.robot.model.RobotModel`."""

    @property
    def name(self) -> str: ...
    @property
    def root(self) -> str: ...
    @property
    def joints(self) -> tuple[Joint, ...]: ...
    @property
    def joint(self) -> dict[str, Joint]: ...
    @property
    def link_names(self) -> tuple[str, ...]: ...
    @property
    def link_index(self) -> dict[str, int]: ...
    @property
    def actuated_joint_names(self) -> tuple[str, ...]: ...
    @property
    def n_dof(self) -> int: ...


class UnknownLinkError(ConfigurationError, KeyError):
    """A link name or index that the robot does not have (the message lists the valid links)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


# --------------------------------------------------------------------------- compile


def _compile(model: KinematicModel):
    """Flatten the tree of ``model`` into the arrays of the module docstring and the ancestor mask."""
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

    arrays = {
        "order": np.ascontiguousarray(order, dtype=np.int64),
        "parent": parent,
        "T_origin": np.ascontiguousarray(T_origin),
        "axis": axis,
        "jtype": jtype,
        "qidx": qidx,
        "mult": mult,
        "offset": offset,
    }
    for a in arrays.values():
        a.setflags(write=False)
    mask.setflags(write=False)
    return arrays, mask


# --------------------------------------------------------------------------- public class


class Kinematics:
    """Batched forward kinematics of a :class:`~fieldplan.robot.model.RobotModel`.

    Configurations ``q`` are ``(n_dof,)`` or ``(..., n_dof)`` [rad | m] in
    ``model.actuated_joint_names`` order (lists/tuples accepted), or a dict
    joint name -> value (scalars or broadcastable arrays). Joint limits are
    **not** enforced here: any finite value is evaluated.
    """

    def __init__(self, model: KinematicModel):
        self.model = model
        self.link_names: tuple[str, ...] = model.link_names
        self.joint_names: tuple[str, ...] = model.actuated_joint_names
        self.n_links = len(self.link_names)
        self.n_dof = model.n_dof
        a, self.ancestors_mask = _compile(model)
        self.order, self.parent, self.T_origin, self.axis = a["order"], a["parent"], a["T_origin"], a["axis"]
        self.jtype, self.qidx, self.mult, self.offset = a["jtype"], a["qidx"], a["mult"], a["offset"]
        i32 = np.int32
        self.native = _core.KinematicTree(
            self.order.astype(i32), self.parent.astype(i32), self.jtype.astype(i32), self.qidx.astype(i32),
            self.T_origin, self.axis, self.mult, self.offset, self.n_dof,
        )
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
            values = list(np.broadcast_arrays(*values))
        except ValueError:
            shapes = {n: v.shape for n, v in zip(self.joint_names, values)}
            raise ConfigurationError(f"joint value shapes do not broadcast: {shapes}") from None
        return np.stack(values, axis=-1)

    @staticmethod
    def _threads(parallel, n: int) -> int:
        """Threads of a batch of n configurations (``parallel=None``: all for large batches)."""
        if parallel is None:
            parallel = n >= PARALLEL_THRESHOLD
        return _core.num_threads() if parallel else 1

    # ------------------------------------------------------------------ fk

    def fk(self, q, *, parallel: bool | None = None, out: np.ndarray | None = None) -> np.ndarray:
        """World transforms ``T_world_link`` of every link, (..., n_links, 4, 4) float64.

        Link axis in ``link_names`` order. ``parallel``: share the batch among
        the core's threads (``None``: when it has >= ``PARALLEL_THRESHOLD`` configs).
        ``out``: optional C-contiguous float64 buffer of the result shape, reused
        and returned (saves the allocation for repeated large batches); one larger
        than :data:`STREAM_BYTES` is written with non-temporal stores, past the caches.
        """
        q = self.as_configuration(q)
        lead = q.shape[:-1]
        N = int(np.prod(lead))
        Q = np.ascontiguousarray(q.reshape(N, self.n_dof))
        shape = lead + (self.n_links, 4, 4)
        threads, stream = self._threads(parallel, N), N * self.n_links * 16 * 8 > STREAM_BYTES
        if out is None:
            return self.native.fk(Q, None, threads, stream).reshape(shape)
        if (
            not isinstance(out, np.ndarray)
            or out.shape != shape
            or out.dtype != np.float64
            or not out.flags.c_contiguous
            or not out.flags.writeable
        ):
            got = (getattr(out, "shape", None), getattr(out, "dtype", type(out).__name__))
            raise ShapeError(f"out must be a writeable C-contiguous float64 array {shape}; got {got}")
        self.native.fk(Q, out.reshape(N, self.n_links, 4, 4), threads, stream)
        return out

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
        Q = np.ascontiguousarray(np.broadcast_to(q, lead + (self.n_dof,)).reshape(N, self.n_dof))
        if lead_p == ():
            P = np.ascontiguousarray(P[None])
        else:
            P = np.ascontiguousarray(np.broadcast_to(P, lead + (K, 3)).reshape(N, K, 3))
        pos, jac = self.native.points_and_jacobians(Q, idx.astype(np.int32), P, self._threads(parallel, N))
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

"""Columns of the two kinds of dataset (Arrow schemas; one Parquet file per chunk).

Labels, one row per sampled configuration:

=============  ==============================  =========================================
column         type                            meaning
=============  ==============================  =========================================
scene          string                          scene key (``"box/0003"``, file stem, ``"empty"``)
index          int64                           position of the configuration in its scene
q              fixed_size_list<double>[n_dof]  configuration [rad | m], actuated-joint order
in_collision   bool                            verdict of ``check_batch``
distance       double (null: no pair)          minimum signed distance [m], < 0 penetration
body_a/body_b  string (null: no pair)          the two bodies (links / obstacles) realising it
point_a/_b     fixed_size_list<double>[3]      witness points on each, world frame [m]
=============  ==============================  =========================================

Plans, one row per problem: ``problem`` (key), ``scene``, ``seed`` (planner
seed), ``status`` (:class:`~fieldplan.PlanStatus` value), ``path``
(list of (n_dof,) waypoints [rad | m]), ``n_waypoints``, ``path_length`` and
``raw_path_length`` [rad], ``min_clearance`` [m] (null unless successful),
``iterations``, ``used_sampling``, ``clamped`` (joints of start/goal moved onto
their limits), ``message``, ``wall_time`` [s].

``wall_time`` is the one column that differs between two runs of the same job
(:data:`RUN_DEPENDENT_COLUMNS`); every other value is a function of the job.
"""

from __future__ import annotations

from ..errors import require

#: Columns whose values depend on the run (the machine's speed), not only on the job.
RUN_DEPENDENT_COLUMNS = ("wall_time",)


def _pa():
    return require("pyarrow", "distributed")


def label_schema(n_dof: int):
    """Arrow schema of a label chunk for a robot of ``n_dof`` actuated joints."""
    pa = _pa()
    point = pa.list_(pa.float64(), 3)
    return pa.schema([
        ("scene", pa.string()),
        ("index", pa.int64()),
        ("q", pa.list_(pa.float64(), n_dof)),
        ("in_collision", pa.bool_()),
        ("distance", pa.float64()),
        ("body_a", pa.string()),
        ("body_b", pa.string()),
        ("point_a", point),
        ("point_b", point),
    ])


def plan_schema(n_dof: int):
    """Arrow schema of a plan chunk for a robot of ``n_dof`` actuated joints."""
    pa = _pa()
    return pa.schema([
        ("problem", pa.string()),
        ("scene", pa.string()),
        ("seed", pa.uint64()),
        ("status", pa.string()),
        ("path", pa.list_(pa.list_(pa.float64(), n_dof))),
        ("n_waypoints", pa.int32()),
        ("path_length", pa.float64()),
        ("raw_path_length", pa.float64()),
        ("min_clearance", pa.float64()),
        ("iterations", pa.int64()),
        ("used_sampling", pa.bool_()),
        ("clamped", pa.list_(pa.string())),
        ("message", pa.string()),
        ("wall_time", pa.float64()),
    ])

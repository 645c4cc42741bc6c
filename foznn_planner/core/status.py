# SPDX-License-Identifier: Apache-2.0
"""The planner's per-tick status vector: its fields, named once (pure).

The core fills it (:class:`~.planner.PlannerOutput`), the node publishes it
(``std_msgs/Float64MultiArray``, ``layout.dim[0].label`` = the names comma-joined), the replay
reads it back and the docs list it, all from :data:`STATUS_FIELDS` / :class:`Status`.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["STATUS_FIELDS", "STATUS_UNITS", "Status", "status_index"]


class Status(IntEnum):
    """Index of each status field.

    T: planner time since the path started [s]; RESIDUAL_NORM: ||epsilon||_2; TRACKING_ERROR:
    flange error [m]; STEP_TIME: wall time of the tick [s]; DEADLINE_MISSES: cumulative count;
    ACTIVE_CONSTRAINTS: active inequality rows; RECOVERED: 1 if the solver restarted from the QP
    reference this tick; STATE_AGE: age of the joint state used [s]; COMMANDED: 1 if a FOZNN
    command was published, 0 for a zero/hold; PATH_RATE: the path rate s_dot in [0, 1] applied
    over the next interval (``task.time_scaling``: below 1 while the path is slowed down to
    the joint limits; 1 without time scaling while commanding; 0 on a hold).  The live target
    (``path_kind: target``, :mod:`.targets`) and the pose task:
    TARGET_FLAGS: bits of :class:`.targets.TargetFlag`
    (fresh, stale, out_of_reach, limited); TARGET_STAMP: header stamp of the target in use [s]
    (0 = none); TARGET_AGE: its age on the planner clock [s]; TARGETS_REJECTED: cumulative
    count of rejected target messages; TARGET_DISTANCE: |p_target - w| [m];
    ORIENTATION_ERROR: ||log3(R_d R^T)|| [rad] (pose task; NaN otherwise).
    """

    T = 0
    RESIDUAL_NORM = 1
    TRACKING_ERROR = 2
    STEP_TIME = 3
    DEADLINE_MISSES = 4
    ACTIVE_CONSTRAINTS = 5
    RECOVERED = 6
    STATE_AGE = 7
    COMMANDED = 8
    PATH_RATE = 9
    TARGET_FLAGS = 10
    TARGET_STAMP = 11
    TARGET_AGE = 12
    TARGETS_REJECTED = 13
    TARGET_DISTANCE = 14
    ORIENTATION_ERROR = 15


#: Field names in order (the message label).
STATUS_FIELDS: tuple[str, ...] = tuple(s.name.lower() for s in Status)
#: Unit of each field ('' for counts and flags).
STATUS_UNITS: dict[str, str] = {
    "t": "s",
    "tracking_error": "m",
    "step_time": "s",
    "state_age": "s",
    "target_stamp": "s",
    "target_age": "s",
    "target_distance": "m",
    "orientation_error": "rad",
}


def status_index(name: str) -> int:
    """Index of a status field by name (ValueError for an unknown name)."""
    return STATUS_FIELDS.index(name)

"""Field types shared by every schema, the base of every wire type, and the
error record of every reply with its closed set of codes."""

from __future__ import annotations

from typing import Annotated, Literal, get_args

import msgspec

from .names import NAME_MAX, NAME_PATTERN

# A name of a thing in the robot's world: a location, a person, an object, a
# task type.  Bounded so that a hostile payload cannot make us hold megabytes.
Name = Annotated[str, msgspec.Meta(min_length=1, max_length=NAME_MAX, pattern=NAME_PATTERN)]
# Free text shown to people (reasons, descriptions).
Text = Annotated[str, msgspec.Meta(max_length=2000)]
# Mission time or a duration, in whole seconds.  Ten years is far beyond any
# mission; the bound stops absurd numbers before they reach the solver.
Seconds = Annotated[int, msgspec.Meta(ge=0, le=315_360_000)]
PositiveSeconds = Annotated[int, msgspec.Meta(ge=1, le=315_360_000)]
Priority = Annotated[int, msgspec.Meta(ge=1, le=1000)]
# What a minute past a soft latest end costs, per unit of priority, in the
# objective's terms (one minute of a later end costs 1): see docs/model.md.
LateCost = Annotated[int, msgspec.Meta(ge=1, le=1000)]

# Upper bounds on the lists and maps of the wire types, for the same reason:
# far above any real robot's (the task layer holds at most a few hundred
# tasks), far below what would exhaust memory or the solver.
FEW = msgspec.Meta(max_length=64)  # a task's parameters, a subtask's events
SOME = msgspec.Meta(max_length=1_000)  # subtasks of a task, objects, blocked paths
MANY = msgspec.Meta(max_length=10_000)  # a map's places, a pool's tasks, schedule entries


class Wire(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The base of every wire and file type: immutable, keyword-only, strict.

    An unknown field is an error, never ignored (``{"prority": 50}`` would
    otherwise give a task the default priority in silence); the options are
    inherited, so every subclass is strict, nested ones included.  A new
    field gets a default, so what older peers send still decodes."""


# Every code an Error may carry: one closed set, each listed in docs/errors.md
# (a test checks both ways).  Grouped as the docs group them.
ErrorCode = Literal[
    # files
    "file_not_found",
    "unreadable_file",
    "malformed_toml",
    "not_a_file",
    "file_too_large",
    # payloads
    "malformed_json",
    "invalid_field",
    "unknown_field",
    # the map, the catalog, pools
    "unknown_location",
    "unknown_task_type",
    "unknown_parameter",
    "missing_parameter",
    "unknown_person",
    "reversed_window",
    "duplicate_task",
    "duplicate_subtask",
    "duplicate_location",
    "unknown_dependency",
    "dependency_cycle",
    "cooldown_without_dependency",
    "hard_end_without_soft_window",
    "hard_end_before_latest_end",
    "reversed_service_window",
    "service_before_window",
    "self_edge",
    "disconnected_map",
    "conflicting_edges",
    "empty_task",
    "mismatch",
    # the slides' checks before solving
    "window_too_small",
    "cooldown_too_short",
    "window_passed",
    "service_window_passed",
    "unreachable",
    # the solver
    "invalid_option",
    "solver_error",
    "solver_status",
    "solver_crashed",
    "bad_chain",
    "too_large",
    "out_of_memory",
    # the layers' requests
    "window_over",
    "pool_full",
    "quota_full",
    "reused_request_id",
    "storage_unavailable",
    "unknown_task",
    "task_over",
    "no_state",
    "no_robot",
    "not_served",
    "internal_error",
    # asking another peer (components/runtime/wire.py, Asker): the same four everywhere
    "unavailable",
    "no_answer",
    "bad_reply",
    "error_reply",
    # configurations and deployment files
    "invalid_config",
    "malformed_config",
    "invalid_zenoh_config",
    "duplicate_peer",
    "no_peers",
    "no_world",
    "no_module",
    "unknown_module",
    "not_a_layer",
    "unknown_host",
    "missing_host",
    "two_clocks",
    "secure_hosts",
    "no_clock",
    # scenarios
    "one_action",
    "duplicate_name",
    "unknown_name",
    # the command line
    "missing_type",
    "missing_owner",
    "missing_window",
    "bad_param",
    "bad_window",
    "bad_speed",
    # recordings and replay
    "bad_key_expression",
    "not_mcap",
    "damaged_recording",
    "cannot_replace",
    "no_deployment",
    "unknown_peer",
    # the command line (components/launcher/discovery.py, runtime/timeofday.py, domain/files.py)
    "not_running",
    "ambiguous_deployment",
    "already_running",
    "unknown_builtin",
    "unknown_timezone",
    "bad_time",
    "no_logs",
    "no_schema",
    # the dashboard's HTTP side (docs/dashboard.md)
    "http_port",
    "http_failed",
    "unauthorized",
    "http_error",
    # security profiles
    "missing_credentials",
    "missing_identity",
    "unknown_identity",
    "credentials_exist",
    # a ROS 2 robot (components/ros2, docs/ros2.md)
    "missing_pose",
    "poses_too_close",
    "missing_extra",
]
ERROR_CODES: frozenset[str] = frozenset(get_args(ErrorCode))


class OpportuneError(Exception):
    """Base of every error Opportune raises past a module (components/errors.py has the tree).

    It lives here, the lowest layer, so that a decoding error of the wire types
    (:class:`~opportune.schemas.codec.DecodeError`) is one too."""


class Error(Wire, frozen=True, kw_only=True):
    """What went wrong and where: the error record of every rejected input.

    ``code`` is one of :data:`ErrorCode` (the table in ``docs/errors.md``);
    ``detail`` is a sentence for a person; ``where`` locates the fault in the
    input (a file and line, a JSON path, a subtask id, a key expression).
    """

    code: ErrorCode
    detail: Text
    where: Text = ""

"""Opportunities and failures: changes of a state parameter a task relies on.

A *domain* event concerns every task that lists its parameter (a VIP appears,
a path is blocked, a timeout); a *specific* one concerns one task (this
coffee was stolen, the receipt was found early).
"""

from __future__ import annotations

from typing import Literal

import msgspec

from .common import Name, Seconds, Text

Scope = Literal["domain", "specific"]


class Opportunity(msgspec.Struct, frozen=True, kw_only=True, tag="opportunity"):
    parameter: Name
    scope: Scope = "domain"
    task_id: Name | None = None  # set for a specific event
    t_s: Seconds = 0
    detail: Text = ""


class Failure(msgspec.Struct, frozen=True, kw_only=True, tag="failure"):
    parameter: Name
    scope: Scope = "domain"
    task_id: Name | None = None
    t_s: Seconds = 0
    detail: Text = ""


Event = Opportunity | Failure

"""A live viewer and editor in the browser: ``situated serve`` (needs ``pip install 'situated[web]'``).

:class:`Session` runs the simulation and answers the pages' messages;
:func:`create_app` serves it with Starlette. Layers can say how their belief
state is shown in their panel with a ``describe_state`` method, and states
with a ``describe`` method (as rule layers' are) describe themselves (see
:mod:`situated.web.describe`). The top layer tells the map and the plan
editor what its plan is through :class:`situated.delivery.PlanLayer`.
"""

from situated.web.describe import DescribesItself as DescribesItself
from situated.web.describe import DescribesState as DescribesState
from situated.web.describe import describe_state as describe_state
from situated.web.describe import format_value as format_value
from situated.web.server import create_app as create_app
from situated.web.session import ControllerKind as ControllerKind
from situated.web.session import Session as Session
from situated.web.session import Status as Status

__all__ = [
    "ControllerKind",
    "DescribesItself",
    "DescribesState",
    "Session",
    "Status",
    "create_app",
    "describe_state",
    "format_value",
]

"""situated: situated robots after Poole & Mackworth, *Artificial Intelligence*, chapter 2.

A robot is a body and a controller. A controller implements a causal
transduction from percept traces to command traces through a belief state, a
state-transition function and a command function. Controllers are built as
hierarchies of layers, each treating the layer below as a virtual body.

With ``SITUATED_PURE=1`` in the environment the package runs its hot path from
the ``.py`` sources instead of the mypyc-compiled modules beside them
(``docs/speed.md``); CI runs the tests both ways.
"""

from situated import _pure

if _pure.is_pure():
    _pure.install()

from situated.body import Body as Body
from situated.body import VirtualBody as VirtualBody
from situated.causality import CausalityError as CausalityError
from situated.causality import check_causality as check_causality
from situated.checkers import CheckError as CheckError
from situated.checkers import check_body as check_body
from situated.checkers import check_controller as check_controller
from situated.checkers import check_hierarchy as check_hierarchy
from situated.checkers import check_layer as check_layer
from situated.controller import Controller as Controller
from situated.controller import FunctionController as FunctionController
from situated.controller import Transduction as Transduction
from situated.controller import transduce as transduce
from situated.errors import SituatedError as SituatedError
from situated.geometry import Point as Point
from situated.geometry import Segment as Segment
from situated.layer import Layer as Layer
from situated.runner import Boundary as Boundary
from situated.runner import Recorder as Recorder
from situated.runner import Runner as Runner
from situated.runner import RunResult as RunResult
from situated.runner import StopReason as StopReason
from situated.trace import FIRST_TICK as FIRST_TICK
from situated.trace import Trace as Trace
from situated.world import Pose as Pose
from situated.world import World as World

__all__ = [
    "FIRST_TICK",
    "Body",
    "Boundary",
    "CausalityError",
    "CheckError",
    "Controller",
    "FunctionController",
    "Layer",
    "Point",
    "Pose",
    "Recorder",
    "RunResult",
    "Runner",
    "Segment",
    "SituatedError",
    "StopReason",
    "Trace",
    "Transduction",
    "VirtualBody",
    "World",
    "check_body",
    "check_causality",
    "check_controller",
    "check_hierarchy",
    "check_layer",
    "transduce",
]

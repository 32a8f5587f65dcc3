"""Applications built from the layers: the programs of the full kitchen system (tracker node,
tidy-up behaviour, the scenario they share) and the thesis' experiments. Nothing below
imports this package. See docs/kitchen.md.

The scenario, the robots' setups, the open monitor and the idle controller need the motion
layer only; the network nodes (``TidyBehaviour``, ``TrackerNode``, ``moving_links``,
``LearnerNode``) are imported on first use, since they need the ``sim`` extra (MuJoCo, Zenoh)."""

from importlib import import_module as _import_module
from typing import TYPE_CHECKING as _TYPE_CHECKING
from typing import Any as _Any

from ._idle import IdleController as IdleController
from ._idle import robot_controls as robot_controls
from ._idle import robot_positions as robot_positions
from ._monitor import OpenMonitor as OpenMonitor
from ._scenario import KITCHEN as KITCHEN
from ._scenario import ROBOTS as ROBOTS
from ._scenario import RobotSetup as RobotSetup
from ._scenario import robot_setup as robot_setup
from ._scenario import scenario_model as scenario_model
from ._scenario import upload_changes as upload_changes

if _TYPE_CHECKING:
    from ._learn import LearnerNode as LearnerNode
    from ._tidy import TidyBehaviour as TidyBehaviour
    from ._track import TrackerNode as TrackerNode
    from ._track import moving_links as moving_links

_LAZY = {
    "LearnerNode": "._learn",
    "TidyBehaviour": "._tidy",
    "TrackerNode": "._track",
    "moving_links": "._track",
}


def __getattr__(name: str) -> _Any:
    if name in _LAZY:
        return getattr(_import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = sorted(
    [name for name in dir() if not name.startswith("_") and name != "annotations"] + list(_LAZY)
)

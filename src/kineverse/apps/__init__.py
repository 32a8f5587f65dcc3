"""Applications built from the layers: the programs of the full kitchen system (tracker node,
tidy-up behaviour, the scenario they share) and the thesis' experiments. Nothing below
imports this package. See docs/kitchen.md."""

from ._idle import IdleController as IdleController
from ._monitor import OpenMonitor as OpenMonitor
from ._scenario import KITCHEN as KITCHEN
from ._scenario import ROBOTS as ROBOTS
from ._scenario import RobotSetup as RobotSetup
from ._scenario import robot_setup as robot_setup
from ._scenario import scenario_model as scenario_model
from ._scenario import upload_changes as upload_changes
from ._tidy import TidyBehaviour as TidyBehaviour
from ._track import TrackerNode as TrackerNode
from ._track import moving_links as moving_links

__all__ = [name for name in dir() if not name.startswith("_")]

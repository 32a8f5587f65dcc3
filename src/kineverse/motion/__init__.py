"""The motion layer: the QP controller, the integrator and recorders, lock exploration,
the configuration tracker, the pushing contact model and controller (docs/design.md §5).
Needs daqp (and matplotlib for plots; coal for pushing)."""

from ._avoidance import CollisionAvoidance as CollisionAvoidance
from ._avoidance_options import AvoidanceOptions as AvoidanceOptions
from ._contact import ContactModel as ContactModel
from ._contact import contact_model as contact_model
from ._contact import rate as rate
from ._contact import surface_shift as surface_shift
from ._explore import explore_goals as explore_goals
from ._integrator import Integrator as Integrator
from ._integrator import Recorder as Recorder
from ._integrator import RunResult as RunResult
from ._integrator import run as run
from ._limits import position_limits as position_limits
from ._loops import ConfigurationSolver as ConfigurationSolver
from ._loops import loop_closure as loop_closure
from ._pushing import PushingController as PushingController
from ._pushing import PushResult as PushResult
from ._qp import ControlledValue as ControlledValue
from ._qp import QPController as QPController
from ._qp import SoftConstraint as SoftConstraint
from ._qp import collect_problem as collect_problem
from ._tracker import ConfigurationTracker as ConfigurationTracker
from ._tracker import TrackerEstimate as TrackerEstimate

__all__ = [name for name in dir() if not name.startswith("_")]

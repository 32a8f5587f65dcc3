"""The simulation layer: a MuJoCo physics simulation of the models (robot velocity-controlled,
objects pushed for real), publishing joint states and noisy pose observations. Needs
``pip install 'kineverse-framework[sim]'``. See docs/sim.md."""

import os as _os

from .._extras import require as _require

_require("kineverse.sim", "sim", "mujoco", "trimesh", "zenoh")

# MuJoCo picks its OpenGL backend when it is imported: offscreen EGL unless told otherwise.
_os.environ.setdefault("MUJOCO_GL", "egl")

from ._disturb import Opening as Opening
from ._disturb import parse_opening as parse_opening
from ._disturb import random_openings as random_openings
from ._local import LocalObject as LocalObject
from ._local import local_model as local_model
from ._local import parse_local_object as parse_local_object
from ._meshes import MeshFiles as MeshFiles
from ._messages import SimKeys as SimKeys
from ._messages import command_message as command_message
from ._messages import observation_message as observation_message
from ._messages import read_command as read_command
from ._messages import read_observation as read_observation
from ._messages import read_state as read_state
from ._messages import state_message as state_message
from ._mjcf import build_mjcf as build_mjcf
from ._node import SimulatorNode as SimulatorNode
from ._observe import PoseObserver as PoseObserver
from ._observe import noise_sigma as noise_sigma
from ._physics import Simulation as Simulation
from ._render import FrameRecorder as FrameRecorder
from ._render import Renderer as Renderer
from ._types import BaseDrive as BaseDrive
from ._types import MjcfScene as MjcfScene
from ._types import SceneChange as SceneChange
from ._types import SimJoint as SimJoint
from ._types import SimulationError as SimulationError

__all__ = [name for name in dir() if not name.startswith("_")]

"""The geometry layer: a coal collision scene kept in sync with the model, with exact
closest points and contacts, collision rules and convex decomposition. Needs the
``geometry`` extra (coal, trimesh, coacd)."""

from .._extras import require as _require

_require("kineverse.geometry", "geometry", "coal", "trimesh")

from ._generate import collision_rules as collision_rules
from ._meshes import MeshCache as MeshCache
from ._meshes import MeshMode as MeshMode
from ._results import ClosestPoints as ClosestPoints
from ._results import Contact as Contact
from ._scene import CollisionScene as CollisionScene
from ._subworld import Subworld as Subworld

__all__ = [name for name in dir() if not name.startswith("_")]

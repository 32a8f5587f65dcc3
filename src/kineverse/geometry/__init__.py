"""The geometry layer: a coal collision scene kept in sync with the model, with exact
closest points and contacts. Needs the ``geometry`` extra (coal, trimesh)."""

from .._extras import require as _require

_require("kineverse.geometry", "geometry", "coal", "trimesh")

from ._meshes import MeshCache as MeshCache
from ._meshes import MeshMode as MeshMode
from ._scene import ClosestPoints as ClosestPoints
from ._scene import CollisionScene as CollisionScene
from ._scene import Contact as Contact
from ._scene import Subworld as Subworld

__all__ = [name for name in dir() if not name.startswith("_")]

"""The estimation layer: learning articulation models from observed poses of parts
(Sturm, Stachniss and Burgard, JAIR 41, 2011), written back as Kineverse operations.
Depends on the math, model and kinematics layers, and on scipy (extra ``estimation``)."""

from .._extras import require as _require

_require("kineverse.estimation", "estimation", "scipy")

from ._estimate import Articulation as Articulation
from ._estimate import Edge as Edge
from ._estimate import estimate_articulation as estimate_articulation
from ._families import FAMILIES as FAMILIES
from ._families import FamilyFit as FamilyFit
from ._families import Noise as Noise
from ._families import fit_family as fit_family
from ._io import Observations as Observations
from ._io import read_observations as read_observations
from ._io import write_observations as write_observations
from ._observations import MIN_OBSERVATIONS as MIN_OBSERVATIONS
from ._observations import as_poses as as_poses
from ._observations import relative_poses as relative_poses
from ._observations import validate_observations as validate_observations
from ._operations import add_articulation as add_articulation
from ._operations import articulation_operations as articulation_operations

__all__ = [name for name in dir() if not name.startswith("_")]

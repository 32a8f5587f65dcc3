"""Kineverse: articulation models as math.

Subpackages follow the layers of the design: :mod:`kineverse.math` (typed symbols,
expressions, augmented gradients, spatial types, compilation, serialization) and
:mod:`kineverse.model` (data tree, constraints, events, operations and their history) and
:mod:`kineverse.kinematics` (frames, joints, URDF in and out, forward kinematics). The
exception hierarchy lives in :mod:`kineverse.errors`.
"""

from . import errors as errors
from . import kinematics as kinematics
from . import math as math
from . import model as model
from .errors import KineverseError as KineverseError

__version__ = "0.1.0"

__all__ = ["KineverseError", "__version__", "errors", "kinematics", "math", "model"]

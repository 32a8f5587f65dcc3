"""The model layer: paths, the data tree, constraints, events, operations and their
history (docs/design.md §3). Depends on the math layer only."""

from ._codec import Decoder as Decoder
from ._codec import Encoder as Encoder
from ._codec import read_json as read_json
from ._constraint import Constraint as Constraint
from ._events import Handle as Handle
from ._events import OperationEvent as OperationEvent
from ._history import Append as Append
from ._history import Change as Change
from ._history import ChangeStats as ChangeStats
from ._history import Delete as Delete
from ._history import InsertAfter as InsertAfter
from ._history import InsertBefore as InsertBefore
from ._history import Replace as Replace
from ._model import Checkpoint as Checkpoint
from ._model import Model as Model
from ._model import save_sequence as save_sequence
from ._operation import Input as Input
from ._operation import Inputs as Inputs
from ._operation import Operation as Operation
from ._operation import Output as Output
from ._operation import operation as operation
from ._operation import operation_type as operation_type
from ._ops import Apply as Apply
from ._ops import Create as Create
from ._ops import Remove as Remove
from ._ops import RemoveConstraint as RemoveConstraint
from ._ops import Set as Set
from ._ops import SetConstraint as SetConstraint
from ._path import Path as Path
from ._path import PathLike as PathLike
from ._path import escape_part as escape_part
from ._path import is_part as is_part
from ._path import unescape_part as unescape_part
from ._prefix import PATH_METADATA as PATH_METADATA
from ._prefix import prefix_document as prefix_document
from ._registry import DEFAULT_REGISTRY as DEFAULT_REGISTRY
from ._registry import Registry as Registry
from ._tree import MISSING as MISSING
from ._tree import find_instances as find_instances
from ._tree import get as tree_get  # noqa: F401 - public under this name
from ._tree import remove as tree_remove  # noqa: F401
from ._tree import set_value as tree_set  # noqa: F401

__all__ = [name for name in dir() if not name.startswith("_")]

"""The network layer: a model server and clients over Eclipse Zenoh (docs/design.md §6).
Needs the ``network`` extra (eclipse-zenoh). See docs/protocol.md."""

from .._extras import require as _require

_require("kineverse.network", "network", "zenoh")

from ._answers import ConflictError as ConflictError
from ._answers import ServerError as ServerError
from ._changes import decode_changes as decode_changes
from ._changes import encode_changes as encode_changes
from ._client import ModelClient as ModelClient
from ._frames import FrameListener as FrameListener
from ._frames import FramePublisher as FramePublisher
from ._frames import joint_state_message as joint_state_message
from ._frames import matrices_from_poses as matrices_from_poses
from ._frames import poses_from_matrices as poses_from_matrices
from ._journal import JournalError as JournalError
from ._limits import Limits as Limits
from ._operations import OperationsClient as OperationsClient
from ._periodic import PeriodicPublisher as PeriodicPublisher
from ._protocol import PROTOCOL_VERSION as PROTOCOL_VERSION
from ._protocol import Keys as Keys
from ._protocol import ProtocolError as ProtocolError
from ._secure import secure_config as secure_config
from ._server import ModelServer as ModelServer
from ._session import free_endpoint as free_endpoint
from ._session import open_session as open_session

__all__ = [name for name in dir() if not name.startswith("_")]

"""The network layer: a model server and clients over Eclipse Zenoh (DESIGN §6).
Needs the ``network`` extra (eclipse-zenoh). Work in progress: see docs/protocol.md."""

from ._client import ModelClient as ModelClient
from ._protocol import PROTOCOL_VERSION as PROTOCOL_VERSION
from ._protocol import Keys as Keys
from ._protocol import ProtocolError as ProtocolError
from ._protocol import decode_changes as decode_changes
from ._protocol import encode_changes as encode_changes
from ._server import ModelServer as ModelServer
from ._session import open_session as open_session

__all__ = [name for name in dir() if not name.startswith("_")]

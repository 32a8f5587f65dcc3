"""The web viewer (interop/tools layer): a viser server in the browser showing a model's
bodies, their collision shapes and frames, one slider per free DoF; live worlds through
the network layer; replays of MCAP recordings. Needs
``pip install 'kineverse-framework[viewer]'``."""

from ._assets import AssetCache as AssetCache
from ._live import LiveViewer as LiveViewer
from ._panel import slider_range as slider_range
from ._replay import ReplayViewer as ReplayViewer
from ._scene import BodyNodes as BodyNodes
from ._viewer import Viewer as Viewer

__all__ = [name for name in dir() if not name.startswith("_")]

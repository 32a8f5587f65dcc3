"""MCAP recordings in the ROS 2 encoding (interop/tools layer): ``/robot_description``
(std_msgs/String, a URDF), ``/tf_static`` and ``/tf`` (tf2_msgs/TFMessage) and
``/joint_states`` (sensor_msgs/JointState), CDR-encoded with rosbags' message
definitions and written with the ``mcap`` library — files Foxglove opens and
``ros2 bag play`` replays. Needs ``pip install 'kineverse-framework[record]'``."""

from ._live import WorldRecorder as WorldRecorder
from ._reader import Recording as Recording
from ._reader import read_recording as read_recording
from ._tree import FrameTree as FrameTree
from ._tree import frame_names as frame_names
from ._writer import TOPICS as TOPICS
from ._writer import McapRecorder as McapRecorder
from ._writer import write_recording as write_recording

__all__ = [name for name in dir() if not name.startswith("_")]

"""Interop and tools layer: ROS 2 over DDS (and rmw_zenoh's format), MCAP recordings.

Subpackages: :mod:`kineverse.interop.ros2` (bridge to ROS 2) and
:mod:`kineverse.interop.mcap` (recordings in the ROS 2 encoding). They may import every
layer below them (math, model, kinematics, geometry, motion, network, sim), never the
applications.
"""

"""The kinematics layer: frames, rigid bodies, joints of every kind, URDF in and out, and
compiled forward kinematics (docs/design.md §4). Depends on the math and model layers."""

from ._base_joints import DiffDriveJoint as DiffDriveJoint
from ._base_joints import OmniBaseJoint as OmniBaseJoint
from ._collision_rules import COLLISION_RULES_SUFFIX as COLLISION_RULES_SUFFIX
from ._collision_rules import RULE_REASONS as RULE_REASONS
from ._collision_rules import CollisionRules as CollisionRules
from ._collision_rules import SetCollisionRules as SetCollisionRules
from ._collision_rules import collision_rules_path as collision_rules_path
from ._confine import confine_meshes as confine_meshes
from ._connect import Connect as Connect
from ._connect import bodies_moving_with as bodies_moving_with
from ._connect import frame_pose as frame_pose
from ._connect import frame_symbols as frame_symbols
from ._connect import frames as frames
from ._connect import insert_joint as insert_joint
from ._fk import ForwardKinematics as ForwardKinematics
from ._frame_poses import FramePoses as FramePoses
from ._joints import BallJoint as BallJoint
from ._joints import ContinuousJoint as ContinuousJoint
from ._joints import FixedJoint as FixedJoint
from ._joints import FloatingJoint as FloatingJoint
from ._joints import Joint as Joint
from ._joints import Limits as Limits
from ._joints import Mimic as Mimic
from ._joints import PlanarJoint as PlanarJoint
from ._joints import PrismaticJoint as PrismaticJoint
from ._joints import RevoluteJoint as RevoluteJoint
from ._joints import ScrewJoint as ScrewJoint
from ._mesh_files import MeshData as MeshData
from ._mesh_files import load_mesh as load_mesh
from ._packages import PackageResolver as PackageResolver
from ._path_joint import PathJoint as PathJoint
from ._types import ArticulatedObject as ArticulatedObject
from ._types import Box as Box
from ._types import Capsule as Capsule
from ._types import Cylinder as Cylinder
from ._types import Frame as Frame
from ._types import Geometry as Geometry
from ._types import Inertial as Inertial
from ._types import Mesh as Mesh
from ._types import RigidBody as RigidBody
from ._types import Shape as Shape
from ._types import Sphere as Sphere
from ._urdf_read import UrdfRobot as UrdfRobot
from ._urdf_read import load_urdf as load_urdf
from ._urdf_read import parse_urdf as parse_urdf
from ._urdf_read import urdf_operations as urdf_operations
from ._urdf_write import frames_urdf as frames_urdf
from ._urdf_write import to_urdf as to_urdf
from ._urdf_write import urdf_type as urdf_type
from ._wheels import WheelSetup as WheelSetup
from ._wheels import find_wheels as find_wheels

__all__ = [name for name in dir() if not name.startswith("_")]

"""ROS message <-> numpy, for rclpy messages and rosbags messages alike (no rclpy import).

Decoders take either kind of message and read it by field name; builders take ``types``
(None: rclpy classes, else a rosbags Typestore). Anything malformed raises AdapterError.
"""

from msg_adapters.builders import (
    depth_to_compressed_depth,
    depth_to_image,
    intrinsics_to_camera_info,
    odometry,
    path_msg,
    pose_stamped,
    rgb_to_compressed,
    rgb_to_image,
    twist,
    twist_stamped,
)
from msg_adapters.camera_info import camera_info_to_intrinsics
from msg_adapters.errors import AdapterError
from msg_adapters.images import image_to_depth, image_to_rgb
from msg_adapters.poses import (
    odometry_to_pose2d,
    path_to_poses2d,
    pose_to_pose2d,
    quaternion_to_yaw,
    twist_to_vw,
    yaw_to_quaternion,
)
from msg_adapters.stamps import ns_to_stamp, stamp_to_ns

__all__ = [
    'AdapterError',
    'camera_info_to_intrinsics',
    'depth_to_compressed_depth',
    'depth_to_image',
    'image_to_depth',
    'image_to_rgb',
    'intrinsics_to_camera_info',
    'ns_to_stamp',
    'odometry',
    'odometry_to_pose2d',
    'path_msg',
    'path_to_poses2d',
    'pose_stamped',
    'pose_to_pose2d',
    'quaternion_to_yaw',
    'rgb_to_compressed',
    'rgb_to_image',
    'stamp_to_ns',
    'twist',
    'twist_stamped',
    'twist_to_vw',
    'yaw_to_quaternion',
]

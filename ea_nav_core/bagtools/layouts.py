"""Topic maps, bodies and camera mounts of public ROS 1 dataset layouts, for fine-tuning.

``ea-nav train --bags run.bag --bag-layout realsense_ros1 ...`` (or ``ea-nav bag-info``) takes
the topics, body and mount of a layout; flags given as well override it. The topic names are
those of the drivers' ROS 1 defaults as documented by their packages; recordings differ (a
namespace, a renamed camera), so check a bag with ``ea-nav bag-info BAG --bag-layout NAME``
before training: it lists what it finds and names each missing role. Bodies are the
platform's size as published by its maker; P_max is this package's estimate (decision: the
tallest step the base drives over without stalling, from its wheel or leg size).

The model needs RGB, depth and odometry: datasets without a depth image (monocular or lidar
only, e.g. SCAND's or RECON's published topics) cannot be used as they are.
"""

from __future__ import annotations

__all__ = ['LAYOUTS', 'layout']

LAYOUTS: dict[str, dict] = {
    # realsense2_camera (ROS 1) with align_depth on, on a TurtleBot-sized base; mount via tf
    'realsense_ros1': {
        'topics': {
            'rgb': '/camera/color/image_raw',
            'depth': '/camera/aligned_depth_to_color/image_raw',
            'info': '/camera/color/camera_info',
            'odom': '/odom',
            'tf_static': '/tf_static',
        },
        'embodiment': 'turtlebot3_burger',
        'mount': 'tf',
    },
    # the same camera recorded with image_transport compression (JPEG colour, compressedDepth)
    'realsense_ros1_compressed': {
        'topics': {
            'rgb': '/camera/color/image_raw/compressed',
            'depth': '/camera/aligned_depth_to_color/image_raw/compressedDepth',
            'info': '/camera/color/camera_info',
            'odom': '/odom',
            'tf_static': '/tf_static',
        },
        'embodiment': 'turtlebot3_burger',
        'mount': 'tf',
    },
    # MuSoHu-style: a ZED 2 on a walking person's helmet (zed_wrapper ROS 1 names); the body is
    # a person (0.3 m deep, 0.5 m wide, 1.75 m tall, steps of 0.2 m), camera at 1.8 m, level
    'zed2_helmet': {
        'topics': {
            'rgb': '/zed2/zed_node/rgb/image_rect_color',
            'depth': '/zed2/zed_node/depth/depth_registered',
            'info': '/zed2/zed_node/rgb/camera_info',
            'odom': '/zed2/zed_node/odom',
        },
        'embodiment': '0.3,0.5,1.75,0.2',
        'mount': '1.8,0.0',
    },
    # Clearpath Jackal (0.508 x 0.430 x 0.250 m) with a RealSense on its top plate
    'jackal_realsense': {
        'topics': {
            'rgb': '/camera/color/image_raw',
            'depth': '/camera/aligned_depth_to_color/image_raw',
            'info': '/camera/color/camera_info',
            'odom': '/jackal_velocity_controller/odom',
            'tf_static': '/tf_static',
        },
        'embodiment': '0.508,0.43,0.25,0.03',
        'mount': 'tf',
    },
}


def layout(name: str) -> dict:
    """A copy of layout `name`; ValueError listing the known ones otherwise."""
    if name not in LAYOUTS:
        raise ValueError(f'unknown bag layout {name!r}; known: {sorted(LAYOUTS)}')
    entry = LAYOUTS[name]
    return {'topics': dict(entry['topics']), 'embodiment': entry['embodiment'],
            'mount': entry['mount']}  # fmt: skip

"""ea_nav: builds with colcon (ament_python) on a ROS machine and installs with pip elsewhere."""

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'ea_nav'

# Each recording under bags/ is a rosbag2 directory (metadata.yaml + .mcap): install it whole.
BAG_DIRS = sorted(d for d in glob('bags/*') if os.path.isdir(d))

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['ea_nav_core*', 'ea_nav_ros*', 'msg_adapters*']),
    package_data={'ea_nav_core': ['checkpoints/*.safetensors', 'checkpoints/*.md']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', sorted(glob('config/*.yaml') + glob('config/*.rviz'))),
        (f'share/{PACKAGE}/config/foxglove', glob('config/foxglove/*.json')),
        (f'share/{PACKAGE}/launch', glob('launch/*.py')),
        (f'share/{PACKAGE}/bags', glob('bags/*.md')),
        *[(f'share/{PACKAGE}/{d}', glob(f'{d}/*')) for d in BAG_DIRS],
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='ea_nav developers',
    maintainer_email='ea-nav@example.com',
    description='Embodiment-aware visual navigation (EA-Nav) for ROS 2 Jazzy',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'ea_nav_node = ea_nav_ros.node:main',
            'ea_nav_lifecycle_node = ea_nav_ros.lifecycle_node:main',
            'ea_nav_sim_bridge = ea_nav_ros.sim_bridge:main',
            'ea_nav_go2_relay = ea_nav_ros.go2_relay:main',
            'ea-nav-replay = ea_nav_ros.replay:main',
            'ea-nav-demo = ea_nav_ros.demo:main',
            'ea-nav = ea_nav_core.cli:main',
        ],
    },
)

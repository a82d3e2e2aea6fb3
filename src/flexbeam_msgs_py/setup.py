"""ament_python build of flexbeam_msgs_py (colcon); pip users install the root pyproject.toml."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'flexbeam_msgs_py'


def _share(subdir: str, pattern: str) -> tuple[str, list[str]]:
    # colcon installs data files relative to this directory; empty globs install nothing.
    return (os.path.join('share', package_name, subdir), sorted(glob(pattern)))


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    # The presets as package data too, so importlib.resources finds them without ROS.
    package_data={package_name: ['config/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        _share('launch', 'launch/*.launch.py'),
        # The params-file presets: their one home (flexbeam_msgs_py.params.files).
        _share('config', 'flexbeam_msgs_py/config/*.yaml'),
        _share('urdf', 'urdf/*'),
    ],
    install_requires=['setuptools'],
    # colcon test runs pytest for packages whose 'test' extra names it.
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='flexbeam developers',
    maintainer_email='flexbeam@example.com',
    description=(
        'flexbeam message contract: parameter schema and params-file loader, topic names, '
        'QoS, message classes, array/message conversions, rosbag2 MCAP writer and reader'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)

"""ament_python build of flexbeam_controller (colcon); pip users install the root pyproject."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'flexbeam_controller'


def _share(subdir: str, pattern: str) -> tuple[str, list[str]]:
    # colcon installs data files relative to this directory; empty globs install nothing.
    return (os.path.join('share', package_name, subdir), sorted(glob(pattern)))


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        _share('launch', 'launch/*.launch.py'),
        _share('urdf', 'urdf/*'),
    ],
    install_requires=['setuptools'],
    # colcon test runs pytest for packages whose 'test' extra names it.
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='flexbeam developers',
    maintainer_email='flexbeam@example.com',
    description=(
        'flexbeam controller: the observer-based joint controller of eq. 51, a beam- '
        'damping variant, the controller node and the combined observer_controller node'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller = flexbeam_controller.executables:controller',
            'observer_controller = flexbeam_controller.executables:observer_controller',
        ],
    },
)

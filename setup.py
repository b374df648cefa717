"""Build script of the tlp_planner_ros ament_python package."""

from glob import glob
import os

from setuptools import Extension
from setuptools import find_packages
from setuptools import setup

package_name = 'tlp_planner_ros'

# Compiled kernels, optional: without a C compiler the build goes on and the core runs the
# same computations in numpy (the interior-point iterations of core/solvers/interior_point.py,
# the path evaluation of core/paths/power.py and core/paths/raster.py).
native = [
    Extension(f'{package_name}.core.{folder}.{name}',
              sources=[f'{package_name}/core/{folder}/{name}.c'],
              extra_compile_args=['-O3', '-std=c99'], libraries=['m'], optional=True)
    for folder, name in (('solvers', '_ipm_native'), ('paths', '_path_native'))]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    # the node's parameter table, read beside tlp_planner_ros/ros/parameters.py
    package_data={f'{package_name}.ros': ['parameters.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), sorted(glob('config/*.yaml'))),
        (os.path.join('share', package_name, 'config', 'examples'),
         sorted(glob('config/examples/*.yaml'))),
    ],
    ext_modules=native,
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='tlp_planner_ros maintainers',
    maintainer_email='maintainers@tlp-planner.dev',
    description='Jerk-limited, time-optimal trajectory planning (TLP-ILM) as a ROS 2 node.',
    license='Apache-2.0',
    extras_require={
        'test': ['pytest'],
    },
    entry_points={
        'console_scripts': [
            'tlp_plan = tlp_planner_ros.offline.cli:main',
            'tlp_planner_node = tlp_planner_ros.ros.node:main',
            'tlp_demo = tlp_planner_ros.ros.demo:main',
            'tlp_bench = tlp_planner_ros.bench.cli:main',
        ],
    },
)

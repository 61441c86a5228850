# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""ament_python package; also installs with pip into a plain virtual environment."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'shaker_twin'

# Every command the package installs (README, "Commands"; docs/nodes.md and docs/bags.md).
CONSOLE_SCRIPTS = [
    'crank_driver = shaker_twin.nodes.crank_driver:main',
    'kinematics = shaker_twin.nodes.kinematics:main',
    'monitor = shaker_twin.nodes.monitor:main',
    'bringup = shaker_twin.cli.bringup:main',
    'record = shaker_twin.cli.record:main',
    'replay = shaker_twin.cli.replay:main',
    'repair = shaker_twin.cli.repair:main',
    'validate = shaker_twin.cli.validate:main',
    'rig_sim = shaker_twin.cli.rig_sim:main',
    'figures = shaker_twin.cli.figures:main',
    'sweep = shaker_twin.cli.sweep:main',
    'screening = shaker_twin.cli.screening:main',
    'design = shaker_twin.cli.design:main',
    'material = shaker_twin.nodes.material:main',
    'calibrate = shaker_twin.cli.calibrate:main',
    'calibrate_material = shaker_twin.cli.calibrate_material:main',
    'rig = shaker_twin.nodes.rig:main',
    'bag_info = shaker_twin.cli.bag_info:main',
    'foxglove_server = shaker_twin.nodes.foxglove_server:main',
]

setup(
    name=PACKAGE,
    version='0.12.5',
    packages=find_packages(exclude=['test', 'test.*', 'benchmarks']),
    # typed (PEP 561): type checkers read the package's own annotations
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        # the parameters, and the RViz config and Foxglove layout (README "Seeing the twin")
        (f'share/{PACKAGE}/config', sorted(glob('config/*.yaml') + glob('config/*.rviz')
                                           + glob('config/*.json'))),
    ],
    python_requires='>=3.10',
    # What pip must bring besides ROS; in a ROS workspace rosdep provides these (package.xml)
    # and colcon does not check them.
    # scipy: calibrate's least-squares fit (scipy.optimize.least_squares; README, "Calibrating
    # the twin to your rig", says why it and not a hand-written Gauss-Newton)
    # lz4: record --chunk-compression lz4 compresses mcap chunks with it (rosbags needs it too,
    # so nothing more is installed; named because the package imports it itself)
    # numba: the material's point mass, stepped particle by particle as compiled loops (the
    # same loop in numpy cost 50 us a step in call overhead: 0.5-7 s a conveying, now ms)
    install_requires=['setuptools', 'numpy', 'scipy', 'PyYAML', 'rosbags', 'mcap', 'lz4',
                      'numba'],
    extras_require={
        # The ROS 2 Jazzy Python stack from PyPI wheels, for a machine without a ROS install.
        'ros': ['ros-jazzy-rclpy[fastrtps]', 'ros-jazzy-common-interfaces'],
        # validate --plots
        'plots': ['matplotlib'],
        # bringup --foxglove, foxglove_server: the vendor's SDK speaks the Foxglove WebSocket
        # protocol (a Rust core: far less CPU per message than a Python server would take)
        'foxglove': ['foxglove-sdk'],
        # benchmarks/dem: each DEM case a task on Dask distributed (a local cluster, or a
        # scheduler's address: dask-jobqueue for Slurm or PBS)
        'dem': ['dask[distributed]'],
        # pytest-xdist: the quick loop on both cores (docs/development.md)
        'test': ['pytest', 'pytest-xdist', 'hypothesis', 'psutil', 'matplotlib',
                 'mcap-ros2-support', 'foxglove-sdk', 'websockets', 'flake8', 'flake8-quotes',
                 'flake8-import-order',
                 'pydocstyle', 'mypy', 'colcon-core', 'colcon-ros', 'colcon-python-setup-py'],
    },
    zip_safe=False,   # PEP 561: a typed package is read from files, not from a zip
    maintainer='shaker_twin maintainers',
    maintainer_email='shaker-twin@example.com',
    description='Digital twin of the three-tray shaking conveyor of Korendiy et al. (2025).',
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)

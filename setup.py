"""ament_python build of csea_ros.

colcon honours ``setup.cfg`` and installs the console scripts into ``lib/csea_ros`` where
``ros2 run`` finds them.  pip ignores ``setup.cfg``'s ``install_scripts`` and puts them into
``bin/``; when ``CSEA_ROS_PIP_LAYOUT=1`` is set (the Makefile does) a small launcher per
executable is generated and installed into ``<prefix>/lib/csea_ros`` as well, so the venv has the
same layout as a colcon install prefix.
"""
import os
import sys

from setuptools import find_packages, setup

PACKAGE = 'csea_ros'

# Executables: ros2 run name -> module:function, one name per executable.  One table so setup.py,
# the pip launchers and the test that checks the ament layout agree.
EXECUTABLES = {
    'csea-sim': 'csea_ros.cli.sim:main',
    'csea-bridge': 'csea_ros.cli.bridge:main',
    'fit_gait': 'csea_ros.cli.fit_gait:main',
    'gait_phase': 'csea_ros.nodes.gait_phase_node:main',
    'reference': 'csea_ros.nodes.reference_node:main',
    'impedance_controller': 'csea_ros.nodes.impedance_controller_node:main',
    'sim_plant': 'csea_ros.nodes.sim_plant_node:main',
    'hardware_bridge': 'csea_ros.nodes.hardware_bridge_node:main',
    'knee_container': 'csea_ros.nodes.container:main',
    'sim_devices': 'csea_ros.nodes.sim_devices_node:main',
    'example_hlc': 'csea_ros.nodes.example_hlc_node:main',
    'recorder': 'csea_ros.nodes.recorder_node:main',
    'csea-run': 'csea_ros.cli.run:main',
    'csea-analyze': 'csea_ros.cli.analyze:main',
    'replay': 'csea_ros.nodes.replay_node:main',
    'csea-design': 'csea_ros.cli.design:main',
}


def _tree(src: str, dst: str) -> list[tuple[str, list[str]]]:
    out = []
    for root, _dirs, files in os.walk(src):
        if files:
            rel = os.path.relpath(root, src)
            out.append((os.path.normpath(os.path.join(dst, rel)),
                        [os.path.join(root, f) for f in sorted(files)]))
    return out


data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]
data_files += _tree('config', 'share/' + PACKAGE + '/config')


def _pip_launchers() -> list[str]:
    """Write one launcher per executable into build/ros2run (pip layout only)."""
    out_dir = os.path.join('build', 'ros2run')
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for name, target in EXECUTABLES.items():
        module, func = target.split(':')
        path = os.path.join(out_dir, name)
        with open(path, 'w', encoding='utf-8') as fh:
            fh.write(f'#!{sys.executable}\n'
                     f'import sys\nfrom {module} import {func}\n'
                     f'sys.exit({func}())\n')
        os.chmod(path, 0o755)
        paths.append(path)
    return paths


if os.environ.get('CSEA_ROS_PIP_LAYOUT') == '1':
    data_files.append(('lib/' + PACKAGE, _pip_launchers()))

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'benchmarks']),
    data_files=data_files,
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='csea_ros developers',
    maintainer_email='csea-ros@example.org',
    description='Knee CSEA of a gait-assistive orthosis: model, control, ROS 2 nodes, analysis',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': [f'{k} = {v}' for k, v in EXECUTABLES.items()],
                  # python-can finds the loopback CAN transport by its interface name
                  'can.interface': ['csea_udp = csea_ros.hardware.can_udp:UdpCanBus']},
)

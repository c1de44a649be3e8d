"""Each ROS package's manifest and setup.py agree with each other and with the contract."""

import contextlib
import runpy
import xml.etree.ElementTree as ET
from pathlib import Path
from unittest import mock

import pytest
import setuptools

SRC = Path(__file__).resolve().parents[2]

# package -> console scripts it must declare (CONTRACT.md section 4)
PACKAGES = {
    'palm_planner': {'palm-plan': 'palm_planner.cli:main',
                     'palm-planner-node': 'palm_planner.planner_node:main',
                     'planner_node': 'palm_planner.planner_node:main'},   # ros2 run palm_planner planner_node
    'palm_sim': {'palm-sim': 'palm_sim.cli:main',
                 'palm-sim-node': 'palm_sim.sim_node:main',
                 'sim_node': 'palm_sim.sim_node:main'},   # ros2 run palm_sim sim_node
    'palm_driver': {'palm-client': 'palm_driver.client:main',
                    'palm-driver': 'palm_driver.driver_node:main',
                    'driver_node': 'palm_driver.driver_node:main',   # ros2 run palm_driver driver_node
                    'palm-bringup': 'palm_driver.bringup:main',
                    'palm-demo': 'palm_driver.demo:main'},
}


def setup_kwargs(package):
    """The keyword arguments of the setup() call in the package's setup.py, run from its folder
    (as pip and colcon run it) with setup() captured."""
    captured = []
    with mock.patch.object(setuptools, 'setup', lambda **kwargs: captured.append(kwargs)), \
            contextlib.chdir(SRC / package):
        runpy.run_path('setup.py')
    assert len(captured) == 1, 'setup.py must call setup() once'
    return captured[0]


@pytest.mark.parametrize('package', sorted(PACKAGES))
def test_package_xml_names_package(package):
    root = ET.parse(SRC / package / 'package.xml').getroot()
    assert root.tag == 'package'
    assert root.get('format') == '3'
    assert root.findtext('name') == package
    assert root.findtext('export/build_type') == 'ament_python'
    assert 'python3-pytest' in [e.text for e in root.findall('test_depend')]


@pytest.mark.parametrize('package', sorted(PACKAGES))
def test_setup_py_matches_manifest(package):
    root = ET.parse(SRC / package / 'package.xml').getroot()
    kwargs = setup_kwargs(package)
    assert kwargs['name'] == package
    assert kwargs['packages'] == [package]
    assert kwargs['version'] == root.findtext('version')
    data_files = dict(kwargs['data_files'])
    assert data_files['share/ament_index/resource_index/packages'] == ['resource/' + package]
    assert data_files['share/' + package] == ['package.xml']
    for files in data_files.values():
        for f in files:
            assert (SRC / package / f).is_file(), f
    assert (SRC / package / 'resource' / package).is_file()
    assert (SRC / package / package / '__init__.py').is_file()


@pytest.mark.parametrize('package', sorted(PACKAGES))
def test_console_scripts(package):
    declared = {}
    for line in setup_kwargs(package)['entry_points'].get('console_scripts', []):
        name, _, target = line.partition('=')
        declared[name.strip()] = target.strip()
    assert declared == PACKAGES[package]


@pytest.mark.parametrize('package', sorted(PACKAGES))
def test_setup_cfg_installs_scripts_for_ros(package):
    """ros2 run finds executables in lib/<package>; setup.cfg must send them there."""
    import configparser
    cfg = configparser.ConfigParser()
    cfg.read(SRC / package / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{package}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{package}'


def test_exec_depends():
    def deps(package):
        root = ET.parse(SRC / package / 'package.xml').getroot()
        return {e.text for e in root.findall('exec_depend')}
    assert {'python3-numpy', 'python3-scipy', 'python3-networkx', 'python3-yaml',
            'rclpy', 'rcl_interfaces', 'geometry_msgs', 'palm_interfaces'} <= deps('palm_planner')
    assert {'palm_planner', 'python3-pymunk'} <= deps('palm_sim')
    assert {'palm_planner', 'palm_interfaces', 'rclpy'} <= deps('palm_driver')

from pathlib import Path

from setuptools import setup

package_name = 'palm_planner'

# The repository's config/ (device, planner, driver and simulator parameters, example parts),
# installed to share/palm_planner/config so that nodes started with `ros2 run` find it
# (palm_planner.config.find_config_dir); absent when the package is built on its own.
config = Path('..') / '..' / 'config'
config_files = [
    (f'share/{package_name}/{d.relative_to(config.parent).as_posix()}', sorted(str(f) for f in d.glob('*.yaml')))
    for d in (config, config / 'parts') if d.is_dir()
]

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    data_files=[
        ('share/ament_index/resource_index/packages',
            ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *config_files,
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Project maintainers',
    maintainer_email='maintainers@users.noreply.project.example',
    description='Planner for the two-palm parts orienter: homing plans and the palm-plan command.',
    license='Apache-2.0',
    extras_require={
        'test': [
            'pytest',
        ],
    },
    entry_points={
        'console_scripts': [
            'palm-plan = palm_planner.cli:main',
            'palm-planner-node = palm_planner.planner_node:main',
            # `ros2 run palm_planner planner_node` in a colcon install (lib/palm_planner/)
            'planner_node = palm_planner.planner_node:main',
        ],
    },
)

from setuptools import setup

package_name = 'palm_planner'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    data_files=[
        ('share/ament_index/resource_index/packages',
            ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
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

from setuptools import setup

package_name = 'palm_sim'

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
    description='Simulator for the two-palm parts orienter (pymunk) and the palm-sim command.',
    license='Apache-2.0',
    extras_require={
        'test': [
            'pytest',
        ],
    },
    entry_points={
        'console_scripts': [
            'palm-sim = palm_sim.cli:main',
            'palm-sim-node = palm_sim.sim_node:main',
            # `ros2 run palm_sim sim_node` in a colcon install (lib/palm_sim/)
            'sim_node = palm_sim.sim_node:main',
        ],
    },
)

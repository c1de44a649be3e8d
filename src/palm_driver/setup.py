from setuptools import setup

package_name = 'palm_driver'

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
    description='Driver for the two-palm parts orienter: executes plans as hinge and tilt setpoints.',
    license='Apache-2.0',
    extras_require={
        'test': [
            'pytest',
        ],
    },
    entry_points={
        'console_scripts': [
            'palm-client = palm_driver.client:main',
            'palm-driver = palm_driver.driver_node:main',
            'palm-bringup = palm_driver.bringup:main',
            'palm-demo = palm_driver.demo:main',
            # `ros2 run palm_driver driver_node` in a colcon install (lib/palm_driver/)
            'driver_node = palm_driver.driver_node:main',
        ],
    },
)

from glob import glob

from setuptools import find_packages, setup

package_name = 'cdpr_accuracy'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.py'))),
        ('share/' + package_name + '/rviz', sorted(glob('rviz/*.rviz'))),
    ],
    python_requires='>=3.10',
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='cdpr_accuracy maintainers',
    maintainer_email='maintainer@example.com',
    description='Certified pose accuracy of cable-driven parallel robots with sagging cables',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'cdpr-accuracy = cdpr_accuracy.cli:main',
            'cdpr_accuracy_node = cdpr_accuracy.ros.node:main',
            'cdpr_accuracy_lifecycle_node = cdpr_accuracy.ros.lifecycle_node:main',
        ],
    },
)

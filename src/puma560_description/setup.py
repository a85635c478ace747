from setuptools import find_packages, setup

package_name = 'puma560_description'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/urdf', ['urdf/puma560_3dof.urdf']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FTC PUMA maintainers',
    maintainer_email='maintainers@ftc-puma.example.org',
    description=(
        'PUMA 560 joints 1-3: URDF in the AKB model frames, and a state publisher for'
        ' /robot_description and /tf of the measured, true and reference arms.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'state_publisher = puma560_description.state_publisher:main',
            'ros2_control_adapter = puma560_description.ros2_control_adapter:main',
        ],
    },
)

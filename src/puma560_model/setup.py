from setuptools import find_packages, setup

package_name = 'puma560_model'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FTC PUMA maintainers',
    maintainer_email='maintainers@ftc-puma.example.org',
    description=(
        'PUMA 560 joints 1-3 rigid-body model (Armstrong-Khatib-Burdick), joint names and'
        ' torque limits; ROS-free.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)

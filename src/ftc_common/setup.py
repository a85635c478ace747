from setuptools import find_packages, setup

package_name = 'ftc_common'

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
        'ROS-free foundations of the FTC packages: parameter tables (one source per '
        'parameter set) and the integer-nanosecond time base.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)

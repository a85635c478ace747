from setuptools import find_packages, setup

package_name = 'ftc_ros'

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
        'Shared ROS 2 plumbing of the FTC graph: topic names and QoS, CDR codec, '
        'validation, diagnostics instrumentation, parameter declaration, process runtime,'
        ' service client.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)

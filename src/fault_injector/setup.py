from glob import glob

from setuptools import find_packages, setup

package_name = 'fault_injector'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        # On PATH after `. install/setup.sh` (colcon adds <prefix>/bin; lib/<pkg> is not).
        ('bin', ['scripts/inject_fault']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FTC PUMA maintainers',
    maintainer_email='maintainers@ftc-puma.example.org',
    description=(
        'Fault profiles of Van & Kang eq. 2 and actuator faults, injected into the PUMA '
        'plant by service call.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'injector = fault_injector.injector_node:main',
            'inject_fault = fault_injector.cli:main',
        ],
    },
)

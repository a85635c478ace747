from glob import glob

from setuptools import find_packages, setup

package_name = 'puma_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FTC PUMA maintainers',
    maintainer_email='maintainers@ftc-puma.example.org',
    description=(
        'PUMA 560 (joints 1-3) plant of Van & Kang (ICIC 2013): AKB dynamics, '
        'uncertainty, fault input, RK4, plant node with sim clock.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant = puma_sim.plant_node:main',
        ],
    },
)

from glob import glob

from setuptools import find_packages, setup

package_name = 'ftc_campaign'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/sets', glob('sets/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FTC PUMA maintainers',
    maintainer_email='maintainers@ftc-puma.example.org',
    description=(
        'Fault-diagnosis campaigns: scenario sets run headless on Dask, scored against a '
        'generalized-momentum baseline.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'campaign = ftc_campaign.cli:main',
        ],
    },
)

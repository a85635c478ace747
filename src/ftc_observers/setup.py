from glob import glob

from setuptools import find_packages, setup

package_name = 'ftc_observers'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*.npz']},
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
        'NN uncertainty observer, super-twisting velocity/fault observer and fault '
        'diagnosis (Van & Kang, ICIC 2013).'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'observer = ftc_observers.observer_node:main',
        ],
    },
)

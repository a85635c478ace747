from glob import glob

from setuptools import find_packages, setup

package_name = 'ftc_analysis'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/scenarios', glob('scenarios/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FTC PUMA maintainers',
    maintainer_email='maintainers@ftc-puma.example.org',
    description=(
        'Offline analysis of the FTC graph: the scenario files, the headless loop, bag '
        'series, metrics, figures, reports.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'analyze = ftc_analysis.analyze:main',
            'paper_report = ftc_analysis.paper:main',
        ],
    },
)

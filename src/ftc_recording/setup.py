from setuptools import find_packages, setup

package_name = 'ftc_recording'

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
        'Recording of the FTC graph: a raw recorder node writing rosbag2 MCAP bags from a'
        ' writer process, and bag tools (info, recover).'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder = ftc_recording.recorder_node:main',
            'bag_tools = ftc_recording.bag_tools:main',
            'play = ftc_recording.player:main',
            'foxglove_bridge = ftc_recording.foxglove_bridge:main',
        ],
    },
)

from setuptools import find_packages, setup

package_name = 'auv_depth_control'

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
    maintainer='AUV depth autopilot maintainers',
    maintainer_email='auv-depth-autopilot@example.org',
    description='Fuzzy-lead depth autopilot for the AUV: controller, set-point, tuning, '
                'bag recording and replay, and the paper experiment.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'depth_controller = auv_depth_control.controller_node:main',
            'setpoint = auv_depth_control.setpoint_node:main',
            'zn_tune = auv_depth_control.tuning:main',
            'loop_design = auv_depth_control.design:main',
            'recorder = auv_depth_control.bag.recorder:main',
            'player = auv_depth_control.bag.player:main',
            'replay_check = auv_depth_control.bag.replay:main',
        ],
    },
)

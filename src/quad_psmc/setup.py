import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'quad_psmc'
# The workspace's top-level config/ (Tables 1-2, scenarios) is installed to share/quad_psmc/config.
here = os.path.dirname(os.path.abspath(__file__))
config_root = os.path.relpath(os.path.join(here, '..', '..', 'config'), here)
config_files = {}
for f in sorted(glob(os.path.join(config_root, '**', '*.yaml'), recursive=True)):
    sub = os.path.relpath(os.path.dirname(f), config_root)
    dest = os.path.normpath(os.path.join('share', package_name, 'config', sub))
    config_files.setdefault(dest, []).append(f)

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ] + sorted(config_files.items()),
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='quad_psmc developers',
    maintainer_email='quad_psmc@example.com',
    description='SIL quadrotor tracking with PSMC, DSMC and NMPC under wind and uncertainty',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant = quad_psmc.nodes.plant_node:main',
            'trajectory = quad_psmc.nodes.trajectory_node:main',
            'controller = quad_psmc.nodes.controller_node:main',
            'recorder = quad_psmc.nodes.recorder_node:main',
            'wind = quad_psmc.nodes.wind_node:main',
            'estimator = quad_psmc.nodes.estimator_node:main',
            'analyze = quad_psmc.cli.analyze:main',
            'dryden = quad_psmc.cli.dryden:main',
            'campaign = quad_psmc.cli.campaign:main',
            'campaign-summary = quad_psmc.cli.campaign_summary:main',
            'envelope = quad_psmc.cli.envelope:main',
            'envelope-summary = quad_psmc.cli.envelope_summary:main',
            'tune = quad_psmc.cli.tune:main',
            'study = quad_psmc.cli.study:main',
            'bag-recover = quad_psmc.cli.bag_recover:main',
            'run-scenario = quad_psmc.cli.run_scenario:cli',
            'play = quad_psmc.nodes.play_node:main',
            'live = quad_psmc.nodes.live_node:main',
        ],
    },
)

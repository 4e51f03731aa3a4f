from setuptools import find_packages, setup

PACKAGE = 'pos_experiment'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='POS pointing maintainers',
    maintainer_email='maintainers@pos-pointing.org',
    description=(
        'Experiments of the POS suite: rosbag2-style MCAP recorder node, orchestrator '
        'running experiments from YAML, metrics and summaries computed from recordings.'),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'recorder_node = pos_experiment.recorder_node:main',
        'run_experiment = pos_experiment.run_experiment:main',
        'summarize = pos_experiment.summarize:main',
        'report = pos_experiment.report:main',
        'replay_node = pos_experiment.replay_node:main',
        'rerun = pos_experiment.rerun:main',
    ]},
)

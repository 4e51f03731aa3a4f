from setuptools import find_packages, setup

PACKAGE = 'pos_trajectory'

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
        'Reference trajectories of the POS suite (circle Eq. 38, inclined ellipse Eq. 39, '
        'hold) and the trajectory node publishing them ahead in chunks.'),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'trajectory_node = pos_trajectory.trajectory_node:main',
    ]},
)

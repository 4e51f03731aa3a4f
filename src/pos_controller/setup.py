from setuptools import find_packages, setup

PACKAGE = 'pos_controller'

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
        'Tilt controllers of the POS suite: independent-axis PID (and MVSTC), and the '
        'controller node.'),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'controller_node = pos_controller.controller_node:main',
    ]},
)

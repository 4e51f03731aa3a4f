from setuptools import find_packages, setup

PACKAGE = 'pos_plant_sim'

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
        'Simulator of the piezo-driven orientation stage: coupled 2x2 dynamics of Shao et '
        'al. 2020 Eq. 27 (exact ZOH), PZT drive chain, differential laser sensors, and '
        'the plant node.'),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'plant_node = pos_plant_sim.plant_node:main',
    ]},
)

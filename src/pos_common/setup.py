from setuptools import find_packages, setup

PACKAGE = 'pos_common'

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
    description='Shared ROS 2 plumbing of the POS suite.',
    license='Apache-2.0',
)

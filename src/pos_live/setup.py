"""Package metadata, data files and executables: setup.cfg."""

from setuptools import setup

setup()

"""ament_python setup for ``ilc_bringup``: launch and scenario files only, no Python module."""

from glob import glob

from setuptools import setup

package_name = "ilc_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=[],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
        (f"share/{package_name}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="ILC time-optimal team",
    maintainer_email="dev@ilc-topt.example",
    description="Launch files and scenario parameter files of the ILC system.",
    license="Apache-2.0",
)

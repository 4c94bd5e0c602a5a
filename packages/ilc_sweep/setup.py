"""ament_python setup for ``ilc_sweep``."""

from setuptools import find_packages, setup

package_name = "ilc_sweep"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="ILC time-optimal team",
    maintainer_email="dev@ilc-topt.example",
    description="Studies as data: cases as Ray tasks, one Parquet table, sweep.html.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "ilc-sweep = ilc_sweep.sweep:main",
        ],
    },
)

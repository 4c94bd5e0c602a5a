"""ament_python setup for ``ilc_recording``."""

from setuptools import find_packages, setup

package_name = "ilc_recording"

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
    description="MCAP recording of every run, bag I/O, QoS metadata, message definitions, replay.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "ilc-record = ilc_recording.recorder:main",
            "ilc-replay = ilc_recording.replay:main",
        ],
    },
)

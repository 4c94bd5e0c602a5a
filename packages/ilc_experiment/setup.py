"""ament_python setup for ``ilc_experiment``."""

from setuptools import find_packages, setup

package_name = "ilc_experiment"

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
    description="The learning experiment: runners, learning loop, oracle, stop rule, reports.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "ilc-experiment = ilc_experiment.experiment:main",
            "ilc-report = ilc_experiment.bag_report:main",
            "ilc-scenario = ilc_experiment.scenario_new:main",
        ],
    },
)

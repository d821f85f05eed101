"""Package discovery only (metadata lives in pyproject.toml).

The Typer app lives in the top-level folder ``cli/`` but installs as ``vheval_cli`` so that no
generic top-level module named ``cli`` lands in site-packages.
"""

from setuptools import find_namespace_packages, find_packages, setup

packages = find_namespace_packages(include=["vheval", "vheval.*"])
packages += ["vheval_cli"] + [f"vheval_cli.{p}" for p in find_packages("cli")]

setup(packages=packages, package_dir={"vheval_cli": "cli"})

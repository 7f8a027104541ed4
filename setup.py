"""The package list: setuptools' find cannot map a folder to a subpackage, and the Alembic
migrations live in the top-level ``migrations/`` folder but install as ``service.migrations``
(the rest of the build is in pyproject.toml)."""

from setuptools import find_packages, setup

setup(
    packages=[
        *find_packages(include=["engine*", "optimizer*", "studies*", "cli*", "service*"]),
        "service.migrations",
        "service.migrations.versions",
    ],
    package_dir={"service.migrations": "migrations"},
)

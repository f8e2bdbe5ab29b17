"""Packaging contract: package.xml, setup.py, setup.cfg, entry points, release files, ROS-free
core."""

from __future__ import annotations

import ast
import configparser
import importlib.metadata
import os
import re
import subprocess
import sys
import textwrap
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import cberb_ros

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "cberb_ros"

REQUIRED_EXEC_DEPENDS = {
    "rclpy",
    "sensor_msgs",
    "geometry_msgs",
    "std_msgs",
    "diagnostic_msgs",
    "rcl_interfaces",
    "rosgraph_msgs",
    "python3-numpy",
    "python3-scipy",
    "python3-matplotlib",
}

# Top-level ROS modules the physics core and the sensor model must never load.
ROS_MODULES = {
    "rclpy",
    "rcl_interfaces",
    "sensor_msgs",
    "geometry_msgs",
    "std_msgs",
    "diagnostic_msgs",
    "rosgraph_msgs",
}

# What the full text of each licence the manifest may name starts with (SPDX identifier).
LICENSE_TEXTS = {
    "Apache-2.0": ("Apache License", "Version 2.0, January 2004"),
}
# A REP 132 (catkin_pkg) version section title: "X.Y.Z (YYYY-MM-DD)".
_CHANGELOG_VERSION = re.compile(r"^([0-9]+\.[0-9]+\.[0-9]+) \(([0-9]{4}-[0-9]{2}-[0-9]{2})\)$")

CONSOLE_SCRIPTS = {
    "cberb": "cberb_ros.cli:main",
    "gyro_sim": "cberb_ros.nodes.gyro_sim:main",
    "rate_estimator": "cberb_ros.nodes.rate_estimator:main",
    "truth_imu": "cberb_ros.nodes.truth_imu:main",
    "gaussian_imu": "cberb_ros.nodes.gaussian_imu:main",
    "ahrs_filter": "cberb_ros.nodes.ahrs_filter:main",
}


def _setup_call() -> ast.Call:
    """The ``setup(...)`` call in setup.py, read statically (no build side effects)."""
    tree = ast.parse((REPO / "setup.py").read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            return node
    raise AssertionError("setup.py has no setup(...) call")


def _setup_keyword(name: str) -> object:
    for keyword in _setup_call().keywords:
        if keyword.arg == name:
            return ast.literal_eval(keyword.value)
    raise AssertionError(f"setup() has no literal {name}= argument")


def _installed_distribution() -> importlib.metadata.Distribution:
    try:
        return importlib.metadata.distribution(PACKAGE)
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("cberb_ros is not pip-installed here (run `make setup`)")


@pytest.fixture(scope="module")
def manifest() -> ET.Element:
    return ET.parse(REPO / "package.xml").getroot()


def test_manifest_identity(manifest: ET.Element) -> None:
    assert manifest.tag == "package"
    assert manifest.get("format") == "3"
    assert manifest.findtext("name") == PACKAGE
    assert manifest.findtext("license") == "Apache-2.0"
    assert (manifest.findtext("description") or "").strip()
    maintainer = manifest.find("maintainer")
    assert maintainer is not None and maintainer.get("email") and (maintainer.text or "").strip()


def test_manifest_dependencies(manifest: ET.Element) -> None:
    exec_depends = {e.text for e in manifest.findall("exec_depend")}
    missing = REQUIRED_EXEC_DEPENDS - exec_depends
    assert not missing, f"package.xml lacks exec_depend {sorted(missing)}"
    assert "python3-pytest" in {e.text for e in manifest.findall("test_depend")}
    assert manifest.findtext("export/build_type") == "ament_python"


def test_versions_agree(manifest: ET.Element) -> None:
    version = manifest.findtext("version")
    assert version == _setup_keyword("version") == cberb_ros.__version__
    assert _installed_distribution().version == version


def test_license_file_is_the_declared_license(manifest: ET.Element) -> None:
    declared = manifest.findtext("license")
    assert declared == _setup_keyword("license")
    assert declared in LICENSE_TEXTS, f"no known text for licence {declared!r}"
    text = (REPO / "LICENSE").read_text(encoding="utf-8")
    head = " ".join(text.split()[:12])
    for marker in LICENSE_TEXTS[declared]:
        assert marker in head, (marker, head)
    # The full text, not a notice pointing at it.
    assert "TERMS AND CONDITIONS FOR USE, REPRODUCTION, AND DISTRIBUTION" in text
    assert "END OF TERMS AND CONDITIONS" in text


def _changelog_sections() -> tuple[str, list[tuple[str, str]]]:
    """Title and (section title, underline) pairs of CHANGELOG.rst, in file order."""
    lines = (REPO / "CHANGELOG.rst").read_text(encoding="utf-8").splitlines()
    overline, title, underline = lines[:3]
    assert set(overline) == {"^"} and overline == underline and len(overline) >= len(title)
    sections = [
        (lines[i].rstrip(), lines[i + 1])
        for i in range(3, len(lines) - 1)
        if lines[i].strip() and lines[i + 1] and set(lines[i + 1]) == {"-"}
    ]
    for name, rule in sections:
        assert len(rule) >= len(name), f"underline shorter than {name!r}"
    return title, sections


def test_changelog_newest_version_is_the_package_version(manifest: ET.Element) -> None:
    title, sections = _changelog_sections()
    assert title == f"Changelog for package {PACKAGE}"
    names = [name for name, _ in sections]
    released = names[1:] if names[:1] == ["Forthcoming"] else names  # unreleased changes first
    versions = [m.group(1) for m in map(_CHANGELOG_VERSION.match, released) if m]
    assert versions and len(versions) == len(released), f"not 'X.Y.Z (YYYY-MM-DD)': {released}"
    key = [tuple(int(part) for part in v.split(".")) for v in versions]
    assert key == sorted(key, reverse=True), f"versions not newest first: {versions}"
    assert versions[0] == manifest.findtext("version")


def test_setup_cfg_only_installs_scripts_into_lib() -> None:
    parser = configparser.RawConfigParser()
    parser.read(REPO / "setup.cfg", encoding="utf-8")
    assert parser.sections() == ["develop", "install"]
    # Underscore keys: setuptools warns about (and will drop) the dashed spellings.
    assert dict(parser["develop"]) == {"script_dir": "$base/lib/cberb_ros"}
    assert dict(parser["install"]) == {"install_scripts": "$base/lib/cberb_ros"}


def test_resource_marker_is_empty_file() -> None:
    marker = REPO / "resource" / PACKAGE
    assert marker.is_file()
    assert marker.stat().st_size == 0


def test_pyproject_holds_tool_config_only() -> None:
    # setup.py must stay the build: colcon's ament_python task invokes it directly.
    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    assert "project" not in config
    assert "build-system" not in config
    pytest_config = config["tool"]["pytest"]["ini_options"]
    assert {m.split(":")[0] for m in pytest_config["markers"]} >= {"slow", "ros"}


def test_ros_wheels_only_in_ros_extra() -> None:
    install_requires = _setup_keyword("install_requires")
    extras = _setup_keyword("extras_require")
    assert isinstance(install_requires, list) and isinstance(extras, dict)
    assert not [r for r in install_requires if r.startswith("ros-") or r == "rclpy"]
    assert "ros-rclpy" in extras["ros"]
    assert "ros-rmw-fastrtps-cpp" in extras["ros"]


def test_console_scripts_declared_in_setup_py() -> None:
    entry_points = _setup_keyword("entry_points")
    assert isinstance(entry_points, dict)
    declared = {}
    for line in entry_points["console_scripts"]:
        name, _, target = line.partition("=")
        declared[name.strip()] = target.strip()
    assert declared == CONSOLE_SCRIPTS


def test_console_scripts_in_installed_metadata() -> None:
    dist = _installed_distribution()
    scripts = {ep.name: ep.value for ep in dist.entry_points if ep.group == "console_scripts"}
    assert scripts == CONSOLE_SCRIPTS


def test_every_source_folder_is_a_package() -> None:
    """find_packages() skips folders without __init__.py, so colcon would not install them.

    (The editable install used for development hides this: it maps the whole tree.)
    """
    source = REPO / PACKAGE
    folders = {p.parent for p in source.rglob("*.py") if "__pycache__" not in p.parts}
    missing = sorted(str(f.relative_to(REPO)) for f in folders if not (f / "__init__.py").is_file())
    assert not missing, f"folders with modules but no __init__.py: {missing}"


def test_ci_entry_point_is_executable() -> None:
    assert os.access(REPO / ".ci" / "run", os.X_OK)


def test_physics_core_does_not_import_rclpy() -> None:
    """Importing every module of the ROS-free layers must leave rclpy unloaded."""
    probe = textwrap.dedent(
        """
        import importlib, pkgutil, sys
        import cberb_ros.model
        import cberb_ros.sensor
        for root in (cberb_ros.model, cberb_ros.sensor):
            for info in pkgutil.walk_packages(root.__path__, root.__name__ + "."):
                importlib.import_module(info.name)
        ros_roots = set(sys.argv[1:])
        ros = sorted(m for m in sys.modules if m.split(".")[0] in ros_roots)
        print(ros)
        sys.exit(1 if ros else 0)
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", probe, *sorted(ROS_MODULES)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr

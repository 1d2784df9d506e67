"""`ros2 run` support: a regular (non-editable) install registers the package in the ament index.

One module-scoped fixture copies the sources into a temporary directory, creates a fresh venv
without pip and installs the project into it with the current interpreter's pip (``--python``,
``--no-deps``: only this project is installed, a few seconds). The tests then check what
DESIGN.md section 4 asks for: the ament index marker, ``share/hybrid_tunnel/package.xml`` (format
3), one executable ``sh`` shim per node in ``lib/hybrid_tunnel/`` that execs the venv's Python
with ``-m ros_nodes.<module>`` and passes its arguments through, whether or not the venv is on
PATH, and one console script per node.

The shims are run against stub node modules written over the installed ones in the temporary
venv, which print the interpreter, prefix, argv and environment they got: that checks the mechanism
without starting ROS.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "hybrid_tunnel"
# ros2 run executable -> ros_nodes module, written out here independently of setup.py
NODES = {
    "load_source": "nodes.load_source",
    "model": "nodes.aeroelastic_model",
    "setpoint_publisher": "nodes.setpoint_publisher",
    "platform": "nodes.motion_platform",
    "profile_player": "nodes.profile_player",
    "supervisor": "nodes.supervisor",
    "recorder": "nodes.recorder",
    "lockstep_clock": "nodes.lockstep_clock",
    "bag_player": "nodes.bag_player",
    "console": "nodes.console",
}


def _ros_packages_imported() -> set[str]:
    """The ROS 2 packages the code imports (rclpy, the message and service packages): what
    package.xml must declare as exec_depend, read from the sources, not copied."""
    found = set()
    for path in [*(REPO / "ros_nodes").rglob("*.py"), *(REPO / "msgs_py").rglob("*.py")]:
        for line in path.read_text(encoding="utf-8").splitlines():
            match = re.match(r"\s*(?:from|import) (rclpy|\w+_msgs|\w+_srvs)\b", line)
            if match:
                found.add(match.group(1))
    return found


EXEC_DEPENDS = _ros_packages_imported()
SOURCES = ("pyproject.toml", "setup.py", "package.xml", "README.md", "sim_core", "msgs_py",
           "ros_nodes")  # fmt: skip
PIP_TIMEOUT_S = 240.0
RUN_TIMEOUT_S = 30.0
STUB = """import json, os, sys
print(json.dumps({"executable": sys.executable, "prefix": sys.prefix, "module": __name__,
                  "argv": sys.argv[1:], "pythonpath": os.environ.get("PYTHONPATH"),
                  "ld_library_path": os.environ.get("LD_LIBRARY_PATH")}))
"""


def _bare_environment() -> dict[str, str]:
    """An environment without the venv on PATH and without the test's own Python settings."""
    env = {key: value for key, value in os.environ.items() if not key.startswith("PYTHON")}
    env.pop("VIRTUAL_ENV", None)
    env["PATH"] = "/usr/bin:/bin"
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


@pytest.fixture(scope="module")
def venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv holding a regular install of the project (no dependencies)."""
    root = tmp_path_factory.mktemp("packaging")
    source = root / "src"
    source.mkdir()
    for name in SOURCES:
        origin = REPO / name
        if origin.is_dir():
            shutil.copytree(origin, source / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(origin, source / name)
    prefix = root / "venv"
    subprocess.run(
        [sys.executable, "-m", "venv", "--without-pip", str(prefix)],
        check=True,
        timeout=RUN_TIMEOUT_S,
    )
    result = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(prefix / "bin" / "python"), "install",
         "--quiet", "--no-deps", "--no-input", "--disable-pip-version-check", str(source)],
        capture_output=True,
        text=True,
        check=False,
        timeout=PIP_TIMEOUT_S,
        env=dict(os.environ, PIP_NO_INPUT="1"),
    )  # fmt: skip
    assert result.returncode == 0, f"pip install failed:\n{result.stdout}\n{result.stderr}"
    return prefix


def _project_version() -> str:
    return tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"][
        "version"
    ]


def test_ament_index_marker(venv: Path) -> None:
    marker = venv / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    assert marker.is_file(), f"ament index marker missing: {marker}"


def test_ament_index_python_finds_the_package(venv: Path) -> None:
    """What `ros2 run` does: find the prefix in AMENT_PREFIX_PATH, list lib/PKG executables."""
    script = f"""
import json, os
from ament_index_python.packages import get_package_prefix, get_package_share_directory
prefix = get_package_prefix({PACKAGE!r})
lib = os.path.join(prefix, "lib", {PACKAGE!r})
executables = sorted(f for f in os.listdir(lib)
                     if os.path.isfile(os.path.join(lib, f)) and os.access(os.path.join(lib, f),
                                                                           os.X_OK))
print(json.dumps([prefix, get_package_share_directory({PACKAGE!r}), executables]))
"""
    env = dict(os.environ, AMENT_PREFIX_PATH=str(venv))
    result = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT_S,
        env=env,
        check=True,
    )
    prefix, share, executables = json.loads(result.stdout)
    assert Path(prefix) == venv
    assert Path(share) == venv / "share" / PACKAGE
    assert executables == sorted(NODES)


def test_package_xml(venv: Path) -> None:
    manifest = venv / "share" / PACKAGE / "package.xml"
    root = ET.parse(manifest).getroot()
    assert root.tag == "package" and root.get("format") == "3", "package.xml must be format 3"
    assert root.findtext("name") == PACKAGE
    assert root.findtext("version") == _project_version(), "package.xml and pyproject versions"
    assert root.findtext("license")
    maintainer = root.find("maintainer")
    assert maintainer is not None and maintainer.get("email")
    assert {e.text for e in root.findall("exec_depend")} == EXEC_DEPENDS
    assert root.findtext("export/build_type") == "ament_python"


@pytest.mark.parametrize("node", sorted(NODES))
def test_shim_file(venv: Path, node: str) -> None:
    shim = venv / "lib" / PACKAGE / node
    assert shim.is_file(), f"{shim} missing"
    mode = shim.stat().st_mode
    assert mode & stat.S_IXUSR and mode & stat.S_IXGRP and mode & stat.S_IXOTH, oct(mode)
    text = shim.read_text(encoding="utf-8")
    assert text.startswith("#!/bin/sh\n"), f"{shim}: shebang {text.splitlines()[0]!r}"
    assert f'-m ros_nodes.{NODES[node]} "$@"' in text
    assert str(venv / "bin" / "python") in text, "the installing interpreter (absolute path)"
    subprocess.run(["sh", "-n", str(shim)], check=True, timeout=RUN_TIMEOUT_S)


def _run_shim(
    shim: Path, args: list[str], cwd: Path, extra_env: dict[str, str] | None = None
) -> dict[str, object]:
    env = _bare_environment()
    env.update(extra_env or {})
    result = subprocess.run(
        [str(shim), *args],
        check=False,
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT_S,
        env=env,
        cwd=cwd,
    )
    assert result.returncode == 0, f"{shim} failed: {result.stderr}"
    reported: dict[str, object] = json.loads(result.stdout)
    return reported


@pytest.fixture(scope="module")
def stubs(venv: Path) -> Path:
    """Node modules of the temporary venv replaced by stubs that report how they were started."""
    package = venv / "lib" / "python3.11" / "site-packages" / "ros_nodes"
    for module in NODES.values():
        relative = module.replace(".", "/") + ".py"
        if (REPO / "ros_nodes" / relative).is_file():
            assert (package / relative).is_file(), f"ros_nodes.{module} not installed"
        (package / relative).write_text(STUB, encoding="utf-8")
    return package


@pytest.mark.parametrize("node", sorted(NODES))
def test_shim_execs_the_venv_python_with_the_node_module(
    venv: Path, stubs: Path, node: str, tmp_path: Path
) -> None:
    args = ["--ros-args", "-p", "loop_rate_hz:=500", "-r", "__ns:=/a b", ""]
    sourced_ros = {"PYTHONPATH": "/opt/ros/jazzy/lib/python3.12/site-packages",
                   "LD_LIBRARY_PATH": "/opt/ros/jazzy/lib"}  # fmt: skip
    reported = _run_shim(venv / "lib" / PACKAGE / node, args, tmp_path, sourced_ros)
    assert Path(str(reported["prefix"])) == venv, "the shim must run the venv's interpreter"
    assert reported["module"] == "__main__" and reported["argv"] == args
    assert reported["pythonpath"] is None and reported["ld_library_path"] is None


def test_shim_keeps_the_environment_on_request(venv: Path, stubs: Path, tmp_path: Path) -> None:
    env = {"PYTHONPATH": str(tmp_path), "LD_LIBRARY_PATH": "/x", "HYBRID_TUNNEL_KEEP_ENV": "1"}
    reported = _run_shim(venv / "lib" / PACKAGE / "recorder", [], tmp_path, env)
    assert reported["pythonpath"] == str(tmp_path) and reported["ld_library_path"] == "/x"


def test_shim_falls_back_to_the_interpreter_that_installed_it(
    venv: Path, stubs: Path, tmp_path: Path
) -> None:
    """A shim copied away from its prefix (no ../../bin/python3.X beside it) still works."""
    moved = tmp_path / "elsewhere" / "lib" / PACKAGE
    moved.mkdir(parents=True)
    shim = moved / "model"
    shutil.copy2(venv / "lib" / PACKAGE / "model", shim)
    reported = _run_shim(shim, ["x"], tmp_path)
    assert Path(str(reported["prefix"])) == venv
    assert Path(str(reported["executable"])).parent == venv / "bin"


def test_console_scripts(venv: Path) -> None:
    (info,) = (venv / "lib" / "python3.11" / "site-packages").glob("hybrid_tunnel-*.dist-info")
    entry_points = (info / "entry_points.txt").read_text(encoding="utf-8")
    for node, module in NODES.items():
        name = "hybrid-tunnel-" + node.replace("_", "-")
        assert f"{name} = ros_nodes.{module}:main" in entry_points, name
        script = venv / "bin" / name
        assert os.access(script, os.X_OK), f"{script} missing or not executable"
        shebang = script.read_text(encoding="utf-8").splitlines()[0]
        assert shebang.startswith(f"#!{venv / 'bin' / 'python'}"), shebang


def test_the_install_is_a_regular_copy(venv: Path) -> None:
    """Editable installs have no data files; this one must hold the package's own files."""
    site = venv / "lib" / "python3.11" / "site-packages"
    assert (site / "ros_nodes" / "__init__.py").is_file()
    assert not list(site.glob("__editable__*")), "expected a regular install, not an editable one"


def test_the_console_page_is_installed_with_its_vendored_chart_library(venv: Path) -> None:
    """The page works offline: its script, style, uPlot and uPlot's licence ship in the wheel."""
    static = venv / "lib" / "python3.11" / "site-packages" / "ros_nodes" / "console" / "static"
    for name in ("index.html", "console.js", "console.css", "uPlot.iife.min.js", "uPlot.LICENSE"):
        assert (static / name).is_file(), f"{name} not installed in {static}"
    page = (static / "index.html").read_text(encoding="utf-8")
    assert "http://" not in page and "https://" not in page, "the page must not load from a CDN"

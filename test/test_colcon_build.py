"""colcon builds the package into a workspace, and `ros2 run` would find its executables.

colcon runs under this interpreter (the venv's, with the ROS 2 PyPI wheels), so its
ament_python task invokes ``setup.py`` with the same python and the installed scripts'
shebang points back at it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("colcon_core", reason="colcon-core is in the [test] extra")
pytest.importorskip("colcon_ros", reason="colcon-ros is in the [test] extra")
ament_packages = pytest.importorskip("ament_index_python.packages")

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "cberb_ros"
EXECUTABLES = ("cberb", "gyro_sim", "rate_estimator", "truth_imu", "gaussian_imu", "ahrs_filter")

# Top-level entries of the repository that are not part of the package source.
_NOT_SOURCE = {
    ".git",
    ".venv",
    "build",
    "install",
    "log",
    ".mypy_cache",
    ".ruff_cache",
    ".pytest_cache",
    ".hypothesis",
}

# ros: the installed nodes run (and the build is best kept off the numerical lane).
pytestmark = [pytest.mark.timeout(180), pytest.mark.ros]


def _ignore(directory: str, names: list[str]) -> set[str]:
    ignored = {n for n in names if n == "__pycache__" or n.endswith(".egg-info")}
    if Path(directory) == REPO:
        ignored |= _NOT_SOURCE & set(names)
    return ignored


def _colcon(args: list[str], *, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    # `python -c` rather than the `colcon` script on PATH guarantees this interpreter.
    runner = "import sys; from colcon_core.command import main; sys.argv[0] = 'colcon'; "
    runner += "sys.exit(main())"
    return subprocess.run(
        [sys.executable, "-c", runner, *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
    )


class Workspace:
    """A built colcon workspace (isolated install layout)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.install_base = root / "install"
        self.prefix = self.install_base / PACKAGE

    def env(self) -> dict[str, str]:
        """Environment as after `source install/setup.bash` on top of this venv."""
        env = dict(os.environ)
        underlay = env.get("AMENT_PREFIX_PATH") or sys.prefix
        env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(self.prefix), underlay])
        site = self.prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}"
        site = site / "site-packages"
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), env.get("PYTHONPATH")]))
        return env


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Workspace:
    root = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(REPO, root / "src" / PACKAGE, ignore=_ignore, symlinks=True)

    env = dict(os.environ)
    env["COLCON_HOME"] = str(root / "colcon_home")  # ignore any user defaults.yaml
    env.pop("COLCON_DEFAULTS_FILE", None)
    result = _colcon(
        [
            "--log-base",
            str(root / "log"),
            "build",
            "--base-paths",
            str(root / "src"),
            "--build-base",
            str(root / "build"),
            "--install-base",
            str(root / "install"),
            "--event-handlers",
            "console_direct+",
        ],
        cwd=root,
        env=env,
    )
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout}\n{result.stderr}"
    return Workspace(root)


def _ros2_run_path(package: str, executable: str) -> Path:
    """Resolve an executable exactly as `ros2 run` does (ros2run.api.get_executable_path)."""
    prefix = ament_packages.get_package_prefix(package)
    return Path(prefix) / "lib" / package / executable


@pytest.mark.parametrize("executable", EXECUTABLES)
def test_ros2_run_finds_executable(
    workspace: Workspace, executable: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("AMENT_PREFIX_PATH", workspace.env()["AMENT_PREFIX_PATH"])
    assert Path(ament_packages.get_package_prefix(PACKAGE)) == workspace.prefix

    path = _ros2_run_path(PACKAGE, executable)
    assert path.is_file(), path
    assert os.access(path, os.X_OK), path
    # colcon ran setup.py with this interpreter, so the wrapper runs in this environment.
    shebang = path.read_text(encoding="utf-8").splitlines()[0]
    assert os.path.realpath(shebang.removeprefix("#!").strip()) == os.path.realpath(sys.executable)


def test_manifest_and_marker_installed(workspace: Workspace) -> None:
    marker = workspace.prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    assert marker.is_file()
    assert (workspace.prefix / "share" / PACKAGE / "package.xml").is_file()


def test_sample_bags_installed(workspace: Workspace) -> None:
    src = REPO / "bags"
    shipped = sorted(str(p.relative_to(src)) for p in src.rglob("*") if p.is_file())
    assert any(name.endswith(".mcap") for name in shipped), f"no sample bag in {src}"
    installed = workspace.prefix / "share" / PACKAGE / "bags"
    got = sorted(str(p.relative_to(installed)) for p in installed.rglob("*") if p.is_file())
    assert got == shipped
    assert any(name.endswith(".mcap") for name in got)


def test_installed_package_shadows_source(workspace: Workspace) -> None:
    """With the workspace sourced, `import cberb_ros` resolves to the install space."""
    _assert_imported_from_install(workspace, "cberb_ros")


def _assert_imported_from_install(workspace: Workspace, module: str) -> None:
    """``module``, imported with the workspace sourced, is the install space's."""
    result = subprocess.run(
        [sys.executable, "-c", f"import {module} as m; print(m.__file__)"],
        cwd=workspace.root,
        env=workspace.env(),
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()).is_relative_to(workspace.prefix), result.stdout


def test_installed_cberb_help_runs(workspace: Workspace) -> None:
    cberb = workspace.prefix / "lib" / PACKAGE / "cberb"
    assert cberb.is_file(), cberb
    result = subprocess.run(
        [str(cberb), "--help"],
        cwd=workspace.root,
        env=workspace.env(),
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "usage" in result.stdout.lower()
    # The physics, bag and demo subcommands are all part of the installed command.
    for sub in ("pull-in", "simulate", "replay", "bag-repair", "demo"):
        assert sub in result.stdout, sub


def test_launch_files_installed(workspace: Workspace, monkeypatch: pytest.MonkeyPatch) -> None:
    """`ros2 launch cberb_ros FILE` finds FILE in the package's share/cberb_ros/launch."""
    src = REPO / "launch"
    shipped = sorted(p.name for p in src.glob("*.launch.py"))
    assert shipped == ["gyro_sim.launch.py", "replay.launch.py"]
    monkeypatch.setenv("AMENT_PREFIX_PATH", workspace.env()["AMENT_PREFIX_PATH"])
    installed = Path(ament_packages.get_package_share_directory(PACKAGE)) / "launch"
    assert installed == workspace.prefix / "share" / PACKAGE / "launch"
    assert sorted(p.name for p in installed.iterdir()) == shipped
    for name in shipped:
        assert (installed / name).read_bytes() == (src / name).read_bytes(), name
    # They import cberb_ros.launching, which the installed package holds.
    _assert_imported_from_install(workspace, "cberb_ros.launching")


def test_installed_params_file_starts_the_installed_gyro_sim(workspace: Workspace) -> None:
    """config/gyro_sim.yaml is installed; the colcon-built gyro_sim starts with it
    (`--ros-args --params-file`), holds its values, runs on /clock and follows truth/imu."""
    pytest.importorskip("rclpy")
    import _rosutil as ru
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu

    params = workspace.prefix / "share" / PACKAGE / "config" / "gyro_sim.yaml"
    assert params.read_bytes() == (REPO / "config" / "gyro_sim.yaml").read_bytes()
    domain = ru.private_domain(37)
    env = workspace.env()
    env.update(ru.child_env(domain))
    argv = [str(workspace.prefix / "lib" / PACKAGE / "gyro_sim"), "--ros-args"]
    argv += ["--params-file", str(params), "-r", "__ns:=/robot"]
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        with ru.Probe(domain) as probe:
            client = probe.client(GetParameters, "/robot/gyro_sim/get_parameters")
            names = ["use_sim_time", "input", "sensitive_axis", "truth_timeout_s", "publish_rate"]
            got = probe.call(client, GetParameters.Request(names=names)).values
            values = [
                Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
                for n, v in zip(names, got, strict=True)
            ]
            assert values == [True, "imu", "xyz", 0.5, 200.0]
            imu: list[Imu] = []
            probe.node.create_subscription(Imu, "/robot/imu/data_raw", imu.append, 100)
            clock = probe.node.create_publisher(Clock, "/clock", 10)
            truth = probe.node.create_publisher(Imu, "/robot/truth/imu", qos_profile_sensor_data)
            t_ns = [10 * ru.NS]

            def step() -> bool:
                t_ns[0] += 20_000_000
                c = Clock()
                c.clock.sec, c.clock.nanosec = divmod(t_ns[0], ru.NS)
                clock.publish(c)
                m = Imu()
                m.angular_velocity.z = 1.5
                m.linear_acceleration.z = 9.81
                truth.publish(m)
                probe.spin_for(0.02)
                return len(imu) > 20 and abs(imu[-1].angular_velocity.z - 1.5) < 0.05

            assert probe.spin_until(step, ru.DEADLINE_S), f"{len(imu)} samples"
            # Samples on the simulated clock, in the frame the file names.
            assert ru.stamp_ns(imu[-1]) >= 10 * ru.NS
            assert imu[-1].header.frame_id == "imu_link"
    finally:
        proc.send_signal(2)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out.decode(errors="replace")[-2000:]


def test_launch_parameters_over_the_params_file_on_the_installed_nodes(
    workspace: Workspace, tmp_path: Path
) -> None:
    """Both colcon-built nodes start as gyro_sim.launch.py starts them with `params_file`:
    the file, then the launch file's own values in a second --params-file keyed by the full
    node name (what launch_ros writes for a Node's dict parameters), which win."""
    pytest.importorskip("rclpy")
    import _rosutil as ru
    import yaml
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import Parameter

    from cberb_ros.launching import node_parameters

    params = workspace.prefix / "share" / PACKAGE / "config" / "gyro_sim.yaml"
    assert yaml.safe_load(params.read_text())["/**/gyro_sim"]["ros__parameters"]["use_sim_time"]
    domain = ru.private_domain(38)
    env = workspace.env()
    env.update(ru.child_env(domain))
    procs = []
    for node, gyro in (("gyro_sim", True), ("rate_estimator", False)):
        # use_sim_time:=false (the argument's default) over the file's true; input unset.
        own = {
            f"/robot/{node}": {"ros__parameters": node_parameters(use_sim_time=False, gyro=gyro)}
        }
        overrides = tmp_path / f"{node}.yaml"
        overrides.write_text(yaml.safe_dump(own))
        argv = [str(workspace.prefix / "lib" / PACKAGE / node), "--ros-args"]
        argv += ["-r", f"__node:={node}", "-r", "__ns:=/robot"]
        argv += ["--params-file", str(params), "--params-file", str(overrides)]
        procs.append(
            subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        )

    def values(probe: ru.Probe, node: str, names: list[str]) -> list[object]:
        client = probe.client(GetParameters, f"/robot/{node}/get_parameters")
        got = probe.call(client, GetParameters.Request(names=names)).values
        return [
            Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
            for n, v in zip(names, got, strict=True)
        ]

    try:
        with ru.Probe(domain) as probe:
            names = ["use_sim_time", "input", "sensitive_axis"]
            # The launch file's value over the file's; the file's where the launch sets none.
            assert values(probe, "gyro_sim", names) == [False, "imu", "xyz"]
            # rate_estimator takes the same file (no section of its own in it) and the same
            # clock; it follows the gyro_sim of its namespace (simulator_node is relative).
            assert values(probe, "rate_estimator", ["use_sim_time", "simulator_node"]) == [
                False,
                "gyro_sim",
            ]
    finally:
        outs = []
        for proc in procs:
            proc.send_signal(2)
            outs.append(proc.communicate(timeout=20)[0])
    for proc, out in zip(procs, outs, strict=True):
        assert proc.returncode == 0, out.decode(errors="replace")[-2000:]

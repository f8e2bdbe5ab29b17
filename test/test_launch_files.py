"""The launch files, checked without ``launch`` and ``launch_ros`` (neither has a wheel).

What needs the real launch system (the nodes started, namespaced, remapped, on /clock) was
tried by hand; README "Launch" says how. Here: the files are valid Python, every argument
has a default and a description, the README lists them, and the logic the launch files
call (cberb_ros.launching) gives the names and command lines the nodes and ``cberb`` take.
test/test_colcon_build.py checks where colcon installs them.
"""

from __future__ import annotations

import ast
import datetime as dt
from pathlib import Path

import pytest

from cberb_ros import launching
from cberb_ros.cli import build_parser
from cberb_ros.interfaces import RECORD_TOPICS
from cberb_ros.launching import LaunchArgumentError
from cberb_ros.sensor.settings import setting

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch"
FILES = ("gyro_sim.launch.py", "replay.launch.py")


def _declarations(path: Path) -> list[ast.Call]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    calls = [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "DeclareLaunchArgument"
    ]
    return sorted(calls, key=lambda c: c.lineno)


def test_launch_folder_holds_the_two_files() -> None:
    assert sorted(p.name for p in LAUNCH.glob("*.launch.py")) == sorted(FILES)


@pytest.mark.parametrize("name", FILES)
def test_launch_file_is_valid_python_with_a_description_function(name: str) -> None:
    path = LAUNCH / name
    source = path.read_text(encoding="utf-8")
    compile(source, str(path), "exec")
    tree = ast.parse(source)
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions  # what launch calls


@pytest.mark.parametrize("name", FILES)
def test_every_argument_has_a_default_and_a_description(name: str) -> None:
    calls = _declarations(LAUNCH / name)
    assert calls, f"{name} declares no argument"
    for call in calls:
        keywords = {k.arg: k.value for k in call.keywords}
        arg = ast.literal_eval(call.args[0])
        assert "default_value" in keywords, f"{name}: {arg} has no default_value"
        description = keywords.get("description")
        assert isinstance(description, ast.Constant), f"{name}: {arg} has no literal description"
        assert str(description.value).strip(), f"{name}: {arg} has an empty description"


def test_gyro_sim_launch_declares_the_stack_arguments() -> None:
    names = [a.name for a in launching.declared_arguments(_source("gyro_sim.launch.py"))]
    assert names == [
        "namespace",
        "input",
        "sensitive_axis",
        "use_sim_time",
        "params_file",
        "imu_topic",
        "truth_topic",
        "with_estimator",
        "record",
        "bag",
    ]


def _source(name: str) -> str:
    return (LAUNCH / name).read_text(encoding="utf-8")


def test_closed_value_sets_are_choices_from_the_settings_schema() -> None:
    args = {a.name: a for a in launching.declared_arguments(_source("gyro_sim.launch.py"))}
    # Empty: the argument sets nothing (params_file's value, else the node's default).
    assert args["input"].choices == ("", *setting("input").choices)
    assert args["sensitive_axis"].choices == ("", *setting("sensitive_axis").choices)
    assert set(setting("input").choices) >= {"command", "imu", "odometry"}
    for flag in ("use_sim_time", "with_estimator", "record"):
        assert args[flag].choices == ("true", "false"), flag
        assert args[flag].default in args[flag].choices
    # Defaults that start publishing at once: both nodes, wall clock, no recorder.
    assert (args["with_estimator"].default, args["use_sim_time"].default) == ("true", "false")
    assert (args["record"].default, args["params_file"].default) == ("false", "")
    assert args["imu_topic"].default == launching.IMU_DATA_RAW_RELATIVE


def test_replay_defaults_to_an_installed_sample_bag() -> None:
    args = {a.name: a for a in launching.declared_arguments(_source("replay.launch.py"))}
    assert args["bag"].default == "$(find-pkg-share cberb_ros)/bags/live_sine"
    assert (ROOT / "bags" / "live_sine" / "metadata.yaml").is_file()
    assert args["with_estimator"].default == "true"


@pytest.mark.parametrize("name", FILES)
def test_readme_lists_every_argument_with_its_default(name: str) -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for a in launching.declared_arguments(_source(name)):
        default = f"`{a.default}`" if a.default else "(empty)"
        assert f"| `{a.name}` | {default} |" in readme, (name, a.name)


def test_declared_arguments_refuses_a_declaration_without_default_or_description() -> None:
    no_default = 'DeclareLaunchArgument("x", description="d")'
    no_description = 'DeclareLaunchArgument("x", default_value="")'
    empty = 'DeclareLaunchArgument("x", default_value="", description=" ")'
    for source, reason in ((no_default, "default"), (no_description, "description")):
        with pytest.raises(LaunchArgumentError, match=reason):
            launching.declared_arguments(source)
    with pytest.raises(LaunchArgumentError, match="description"):
        launching.declared_arguments(empty)


# --- what the launch files compute ------------------------------------------------------------
@pytest.mark.parametrize(
    ("pushed", "namespace", "expected"),
    [
        (None, "", "/"),
        (None, "robot1", "/robot1"),
        (None, "/robot1", "/robot1"),
        ("/fleet", "robot1", "/fleet/robot1"),
        ("/fleet", "/robot1", "/robot1"),  # absolute: the pushed namespace does not apply
        ("/fleet", "", "/fleet"),
    ],
)
def test_namespace_as_launch_ros_resolves_it(pushed: str | None, namespace: str, expected: str):
    assert launching.absolute_namespace(pushed, namespace) == expected


@pytest.mark.parametrize("bad", ["1robot", "robot-1", "a//b", "robot1/", "ro bot"])
def test_bad_namespace_is_refused_with_the_reason(bad: str) -> None:
    with pytest.raises(LaunchArgumentError, match=r"namespace .*(token|allowed)"):
        launching.absolute_namespace(None, bad)


def test_gyro_remappings() -> None:
    assert launching.gyro_remappings("imu/data_raw", "") == []
    assert launching.gyro_remappings("/imu/data", "") == [("imu/data_raw", "/imu/data")]
    assert launching.gyro_remappings("imu/data_raw", "/sim/imu") == [
        ("truth/imu", "/sim/imu"),
        ("truth/odom", "/sim/imu"),
    ]
    for bad in ("", "imu//data", "9imu"):
        with pytest.raises(LaunchArgumentError, match="imu_topic"):
            launching.gyro_remappings(bad, "")


def test_node_parameters_set_use_sim_time_always_and_the_rest_when_given() -> None:
    assert launching.node_parameters(use_sim_time=False, gyro=True) == {"use_sim_time": False}
    both = {"use_sim_time": True, "sensitive_axis": "z"}
    assert launching.node_parameters(use_sim_time=True, sensitive_axis="z", gyro=False) == both
    gyro = launching.node_parameters(
        use_sim_time=True, sensitive_axis="z", rate_input="imu", gyro=True
    )
    assert gyro == {**both, "input": "imu"}
    # rate_estimator has no `input` parameter: it is never sent there.
    estimator = launching.node_parameters(use_sim_time=True, rate_input="imu", gyro=False)
    assert "input" not in estimator


def test_record_topics_follow_namespace_and_remap() -> None:
    root = launching.record_topics("/")
    assert root == list(RECORD_TOPICS)
    moved = launching.record_topics("/robot1", [("imu/data_raw", "/imu/data")])
    expected = [
        "/diagnostics"
        if t == "/diagnostics"
        else "/imu/data"
        if t == "/imu/data_raw"
        else "/robot1" + t
        for t in RECORD_TOPICS
    ]
    assert moved == expected
    relative = launching.record_topics("/robot1", [("imu/data_raw", "imu/data")])
    assert "/robot1/imu/data" in relative and "/robot1/imu/data_raw" not in relative


def test_record_command_parses_as_cberb_record_with_the_bag_directory() -> None:
    topics = launching.record_topics("/robot1")
    cmd = launching.record_command("cberb", "run1", topics)
    assert cmd[0] == "cberb"
    args = build_parser().parse_args(cmd[1:])
    assert args.command == "record"
    assert args.output_dir == "run1"
    assert args.topics == topics


def test_play_command_parses_as_cberb_play_with_clock() -> None:
    cmd = launching.play_command(
        "cberb", "bags/live_sine", rate="2.0", delay="0", loop=True, topics=["/imu/data_raw"]
    )
    args = build_parser().parse_args(cmd[1:])
    assert (args.command, args.bag, args.clock, args.loop) == ("play", "bags/live_sine", True, True)
    assert (args.rate, args.delay, args.topics) == (2.0, 0.0, ["/imu/data_raw"])
    for name, rate, delay in (("rate", "0", "1"), ("rate", "nan", "1"), ("delay", "1", "-1")):
        with pytest.raises(LaunchArgumentError, match=name):
            launching.play_command("cberb", "b", rate=rate, delay=delay, loop=False, topics=[])


def test_play_topics_leave_out_only_the_replaced_estimate() -> None:
    bag = ["/rate_estimate", "/imu/data_raw", "/robot1/rate_estimate", "/modal_frequencies"]
    assert launching.play_topics(bag, None) == sorted(bag)
    assert launching.play_topics(bag, "/rate_estimate") == [
        "/imu/data_raw",
        "/modal_frequencies",
        "/robot1/rate_estimate",
    ]


def test_default_bag_dir_is_named_by_the_time() -> None:
    when = dt.datetime(2026, 1, 2, 3, 4, 5)
    assert launching.default_bag_dir(when) == "cberb_2026_01_02-03_04_05"


def test_bool_values() -> None:
    assert [launching.is_true(v) for v in ("true", "True", "1", "false", "0")] == [
        True,
        True,
        True,
        False,
        False,
    ]
    with pytest.raises(LaunchArgumentError, match="boolean"):
        launching.is_true("yes")


def test_estimator_parameters_of_bag_are_what_the_estimator_cannot_follow() -> None:
    """replay.launch.py starts rate_estimator with the bag's axis and read-only settings."""
    from cberb_ros.bags.config import GyroConfig
    from cberb_ros.sensor.settings import CHECKED_NAMES, setting

    values = {"sensitive_axis": "xyz", "device_spread": 0.002, "seed": 11, "beam_width": 9e-6}
    config = GyroConfig.from_parameters({**values, "vdc_drive": 11.0}, source="simulate")
    params = launching.estimator_parameters_of_bag(config.custom_data())
    assert list(params) == ["sensitive_axis", *CHECKED_NAMES]
    assert {k: params[k] for k in values} == values
    assert params["quality_factor"] == setting("quality_factor").default
    assert "vdc_drive" not in params  # live: followed from the player
    assert launching.estimator_parameters_of_bag({}) == {}
    source = _source("replay.launch.py")
    assert "estimator_parameters_of_bag(reader.read_custom_data())" in source

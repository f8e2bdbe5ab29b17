"""gyro_sim and rate_estimator together, in one namespace, on one clock.

    ros2 launch cberb_ros gyro_sim.launch.py
    ros2 launch cberb_ros gyro_sim.launch.py namespace:=/robot1 input:=imu use_sim_time:=true \
        params_file:=$(ros2 pkg prefix cberb_ros)/share/cberb_ros/config/gyro_sim.yaml

Every argument: ``ros2 launch cberb_ros gyro_sim.launch.py --show-args`` and the README's
"Launch" section. The arguments that a params file may also set (``input``,
``sensitive_axis``) are set over it only when given; ``use_sim_time`` is always set, the
same on both nodes.
"""

from __future__ import annotations

import os

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage

from cberb_ros.launching import (
    BOOL_CHOICES,
    LaunchArgumentError,
    absolute_namespace,
    default_bag_dir,
    gyro_remappings,
    is_true,
    node_parameters,
    record_command,
    record_topics,
)
from cberb_ros.sensor.settings import setting

PACKAGE = "cberb_ros"

# A setting's choices come from the settings schema, as the nodes' own checks do.
ARGUMENTS = [
    DeclareLaunchArgument(
        "namespace",
        default_value="",
        description="namespace of both nodes (relative names resolve under a pushed "
        "namespace); empty: the root, or the namespace a bringup file pushed",
    ),
    DeclareLaunchArgument(
        "input",
        default_value="",
        description="what drives gyro_sim's rate: command (spin_rate_cmd), imu (truth/imu) "
        "or odometry (truth/odom); empty: params_file's value, else command",
        choices=["", *setting("input").choices],
    ),
    DeclareLaunchArgument(
        "sensitive_axis",
        default_value="",
        description="axis the gyro measures (xyz: one gyro on each body axis), on both nodes; "
        "empty: params_file's value, else x",
        choices=["", *setting("sensitive_axis").choices],
    ),
    DeclareLaunchArgument(
        "use_sim_time",
        default_value="false",
        description="both nodes run on /clock (set over params_file, so the two agree)",
        choices=BOOL_CHOICES,
    ),
    DeclareLaunchArgument(
        "params_file",
        default_value="",
        description="parameter file for both nodes (--params-file), e.g. the installed "
        "share/cberb_ros/config/gyro_sim.yaml; empty: the nodes' defaults",
    ),
    DeclareLaunchArgument(
        "imu_topic",
        default_value="imu/data_raw",
        description="topic gyro_sim publishes its Imu on (remap of imu/data_raw), "
        "e.g. /imu/data; relative names resolve in the namespace",
    ),
    DeclareLaunchArgument(
        "truth_topic",
        default_value="",
        description="topic gyro_sim reads the truth from with input imu or odometry "
        "(remap of truth/imu and truth/odom); empty: those names",
    ),
    DeclareLaunchArgument(
        "with_estimator",
        default_value="true",
        description="also start rate_estimator (it follows this gyro_sim's parameters)",
        choices=BOOL_CHOICES,
    ),
    DeclareLaunchArgument(
        "record",
        default_value="false",
        description="also start cberb record of the nodes' topics into the bag directory",
        choices=BOOL_CHOICES,
    ),
    DeclareLaunchArgument(
        "bag",
        default_value="",
        description="bag directory record:=true creates (must not exist); empty: "
        "cberb_YYYY_MM_DD-HH_MM_SS in the working directory",
    ),
]


def _value(context: LaunchContext, name: str) -> str:
    return LaunchConfiguration(name).perform(context)


def _entities(context: LaunchContext) -> list[object]:
    """The nodes and the recorder, from the arguments' values."""
    pushed = context.launch_configurations.get("ros_namespace")
    namespace = absolute_namespace(pushed, _value(context, "namespace"))
    remaps = gyro_remappings(_value(context, "imu_topic"), _value(context, "truth_topic"))
    use_sim_time = is_true(_value(context, "use_sim_time"))
    params_file = _value(context, "params_file")
    files: list[object] = []
    if params_file:
        if not os.path.isfile(params_file):
            msg = f"params_file {params_file!r}: no such file"
            raise LaunchArgumentError(msg)
        files.append(params_file)
    axis = _value(context, "sensitive_axis")
    entities: list[object] = [
        Node(
            package=PACKAGE,
            executable="gyro_sim",
            name="gyro_sim",
            namespace=namespace,
            parameters=[
                *files,
                node_parameters(
                    use_sim_time=use_sim_time,
                    sensitive_axis=axis,
                    rate_input=_value(context, "input"),
                    gyro=True,
                ),
            ],
            remappings=remaps,
            output="screen",
        )
    ]
    if is_true(_value(context, "with_estimator")):
        entities.append(
            Node(
                package=PACKAGE,
                executable="rate_estimator",
                name="rate_estimator",
                namespace=namespace,
                parameters=[
                    *files,
                    node_parameters(use_sim_time=use_sim_time, sensitive_axis=axis, gyro=False),
                ],
                output="screen",
            )
        )
    if is_true(_value(context, "record")):
        bag = _value(context, "bag") or default_bag_dir()
        if os.path.exists(bag):
            msg = f"bag {bag!r}: exists already; cberb record writes a new directory"
            raise LaunchArgumentError(msg)
        cberb = ExecutableInPackage("cberb", PACKAGE).perform(context)
        entities.append(
            ExecuteProcess(
                cmd=record_command(cberb, bag, record_topics(namespace, remaps)),
                name="cberb_record",
                output="screen",
            )
        )
    return entities


def generate_launch_description() -> LaunchDescription:
    """The launch description ``ros2 launch cberb_ros gyro_sim.launch.py`` runs."""
    return LaunchDescription([*ARGUMENTS, OpaqueFunction(function=_entities)])

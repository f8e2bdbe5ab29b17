"""A recorded run fed back into ROS: ``cberb play`` of a bag with /clock, the nodes on it.

    ros2 launch cberb_ros replay.launch.py bag:=my_run
    ros2 launch cberb_ros replay.launch.py with_estimator:=false loop:=true

``cberb play`` publishes the bag's topics at their recorded spacing and /clock from the
bag's log time; rate_estimator runs with ``use_sim_time``, starts with the bag's axis and
read-only settings (device, seed, device_spread) and follows the player's live parameters
(the bag's operating point), publishing a new ``rate_estimate`` in place of the
recorded one. The stack's own nodes, included next to this file, take ``use_sim_time:=true``.
The launch ends when the bag has played (unless ``loop``).
"""

from __future__ import annotations

import os

from launch import LaunchContext, LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    ExecuteProcess,
    OpaqueFunction,
    RegisterEventHandler,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage, FindPackageShare

from cberb_ros.launching import (
    BOOL_CHOICES,
    RATE_ESTIMATE_RELATIVE,
    LaunchArgumentError,
    absolute_namespace,
    estimator_parameters_of_bag,
    is_true,
    play_command,
    play_topics,
    resolve_topic,
)

PACKAGE = "cberb_ros"
# cberb play's node: it declares the bag's gyro_sim parameters for rate_estimator to follow.
PLAYER_NODE = "/cberb_player"

ARGUMENTS = [
    DeclareLaunchArgument(
        "bag",
        default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), "bags", "live_sine"]),
        description="bag directory or .mcap file to play; default: the installed sample "
        "bag live_sine (a cberb record of gyro_sim and rate_estimator)",
    ),
    DeclareLaunchArgument(
        "rate",
        default_value="1.0",
        description="playback speed factor (recorded spacing divided by it)",
    ),
    DeclareLaunchArgument(
        "loop",
        default_value="false",
        description="restart the bag at its end until Ctrl-C (/clock jumps back)",
        choices=BOOL_CHOICES,
    ),
    DeclareLaunchArgument(
        "delay",
        default_value="3.0",
        description="seconds cberb play waits before the first message (rate_estimator "
        "and the stack start meanwhile)",
    ),
    DeclareLaunchArgument(
        "namespace",
        default_value="",
        description="namespace of rate_estimator: the one the bag's gyro topics were "
        "recorded in (gyro_sim.launch.py namespace:=...); empty: the root",
    ),
    DeclareLaunchArgument(
        "with_estimator",
        default_value="true",
        description="start rate_estimator on /clock at the bag's operating point; the "
        "recorded rate_estimate is then not played",
        choices=BOOL_CHOICES,
    ),
]


def _value(context: LaunchContext, name: str) -> str:
    return LaunchConfiguration(name).perform(context)


def _entities(context: LaunchContext) -> list[object]:
    from cberb_ros.bags import BagError, BagReader

    bag = _value(context, "bag")
    with_estimator = is_true(_value(context, "with_estimator"))
    pushed = context.launch_configurations.get("ros_namespace")
    namespace = absolute_namespace(pushed, _value(context, "namespace"))
    estimate = resolve_topic(RATE_ESTIMATE_RELATIVE, namespace) if with_estimator else None
    try:
        with BagReader(bag) as reader:
            topics = play_topics(reader.topics, estimate)
            # What the estimator cannot follow live (the axis, the drawn xyz devices).
            at_start = estimator_parameters_of_bag(reader.read_custom_data())
    except (BagError, OSError) as exc:
        msg = f"bag: {exc}"
        raise LaunchArgumentError(msg) from None
    cmd = play_command(
        ExecutableInPackage("cberb", PACKAGE).perform(context),
        os.fspath(bag),
        rate=_value(context, "rate"),
        delay=_value(context, "delay"),
        loop=is_true(_value(context, "loop")),
        topics=topics,
    )
    player = ExecuteProcess(cmd=cmd, name="cberb_play", output="screen")
    entities: list[object] = [
        player,
        RegisterEventHandler(
            OnProcessExit(
                target_action=player,
                on_exit=[EmitEvent(event=Shutdown(reason="cberb play ended"))],
            )
        ),
    ]
    if with_estimator:
        entities.append(
            Node(
                package=PACKAGE,
                executable="rate_estimator",
                name="rate_estimator",
                namespace=namespace,
                parameters=[{"use_sim_time": True, "simulator_node": PLAYER_NODE, **at_start}],
                output="screen",
            )
        )
    return entities


def generate_launch_description() -> LaunchDescription:
    """The launch description ``ros2 launch cberb_ros replay.launch.py`` runs."""
    return LaunchDescription([*ARGUMENTS, OpaqueFunction(function=_entities)])

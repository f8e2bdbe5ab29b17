"""`cberb ahrs`'s live part: the robot-stack chains as real nodes exchanging real messages.

One process, one private context, one executor: ``truth_imu`` publishes ``/truth/imu``; each
chain is a gyro node and an ``ahrs_filter`` in the chain's namespace, the gyro reading
``/truth/imu`` and publishing ``<ns>/imu/data_raw``, the filter reading both and publishing
``<ns>/imu/data``:

* ``cberb``: gyro_sim, three-axis (``sensitive_axis: xyz``), driven by the truth
  (``input: imu``): its rate and its specific force, which the sensor model turns into the
  device's acceleration error;
* ``cberb_no_g``: the same gyro_sim reading the truth through a relay that marks the
  acceleration "not provided" (REP 145), so the sensor model feels none: the gyro's noise
  alone;
* ``gaussian``: gaussian_imu, gz-sensors' Gaussian gyro with the CBERB gyro's white noise;
* ``ideal``: gaussian_imu with no noise at all (the truth's own rate, on the same path):
  the filter's own error floor (its first-order integration).

A recorder node takes ``/truth/imu`` and every ``<ns>/imu/data``. The truth holds its static
start until every subscriber of ``/truth/imu`` is matched, then runs its script once.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..interfaces import NS_PER_S, TRUTH_IMU
from ..model.errors import CberbError, ParameterError
from ..robot.baseline import cberb_arw_rad_s_per_sqrt_hz, cberb_rest_error_rad_s
from ..robot.comparison import ChainRecord, Comparison, compare
from ..robot.gaussian_imu import GaussianGyroNoise
from ..sensor.settings import defaults as gyro_defaults
from ..sensor.settings import setting

__all__ = [
    "CHAINS",
    "DEFAULT_CHAINS",
    "ChainOptions",
    "RunError",
    "cberb_chain_support",
    "run_chains",
]

CHAINS = ("cberb", "cberb_no_g", "gaussian", "ideal")
DEFAULT_CHAINS = ("cberb", "gaussian", "ideal")
_LABELS = {
    "cberb": "CBERB gyro_sim (xyz)",
    "cberb_no_g": "CBERB, no acceleration input",
    "gaussian": "Gaussian IMU (gz-sensors)",
    "ideal": "ideal gyro (truth)",
}
_CBERB_CHAINS = ("cberb", "cberb_no_g")
_SPIN_S = 0.02
# Every chain's nodes share one executor (one Python thread): at 100 Hz four chains keep up
# on a loaded two-core machine; at 200 Hz the three-axis gyro_sims' ticks ran late, and a
# late tick back-fills its samples with the truth it holds (gaps, rate errors in turns).
DEFAULT_RATE_HZ = 100.0


class RunError(CberbError, RuntimeError):
    """The chains could not run (no ROS, no messages before the deadline)."""


def cberb_chain_support() -> str:
    """Why gyro_sim cannot be the CBERB chain's gyro (input: imu, three axes); "" if it can."""
    try:
        source = setting("input")
    except ParameterError:
        return "gyro_sim has no `input` setting (needs input: imu)"
    if "imu" not in source.choices:
        return f"gyro_sim's `input` allows {', '.join(source.choices)}; the chain needs imu"
    if "xyz" not in setting("sensitive_axis").choices:
        return "gyro_sim's `sensitive_axis` has no xyz (three gyros)"
    return ""


@dataclass(frozen=True)
class ChainOptions:
    """What `cberb ahrs` runs.

    Attributes:
        duration_s: length of the truth's script, s.
        rate_hz: truth_imu's and gyro_sim's rate, Hz.
        gain: the filters' accelerometer gain, 1/s.
        chains: the chains to run, of ``CHAINS``.
        seed: seed of both gyros' noise.
        gaussian: the Gaussian gyro's noise (None: the CBERB gyro's white noise at
            ``rate_hz`` with gz-sensors' ADIS16448 bias terms).
        gyro_sim: gyro_sim parameter overrides, over ``PRODUCT_GYRO`` and gyro_sim's
            defaults.
        startup_timeout_s: deadline for every chain's first estimate, s.
    """

    duration_s: float = 60.0
    rate_hz: float = DEFAULT_RATE_HZ
    gain: float = 0.5
    chains: tuple[str, ...] = DEFAULT_CHAINS
    seed: int = 0
    gaussian: GaussianGyroNoise | None = None
    gyro_sim: Mapping[str, Any] = field(default_factory=dict)
    startup_timeout_s: float = 30.0


PRODUCT_GYRO: Mapping[str, Any] = {
    "mode_match_tracking": True,
    "mode_match_tracking_bandwidth_hz": 10.0,
}
"""What the chains' gyro_sim takes over its defaults: the mode-matching loop of the installed
``config/gyro_sim.yaml`` (a test holds the two together). Without the loop, gravity across
a gyro's drive axis reopens its split: about 1.7 rad/s at rest (``--set
mode_match_tracking=false`` shows it)."""


def _rate_only_relay(context: Any, namespace: str, topic: str) -> Any:
    """A node republishing /truth/imu on ``topic`` with the acceleration marked not provided."""
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    from ._common import INPUT_QOS, SENSOR_QOS

    node = Node("rate_only_relay", namespace=namespace, context=context)
    pub = node.create_publisher(Imu, topic, SENSOR_QOS)

    def relay(msg: Imu) -> None:
        msg.linear_acceleration.x = msg.linear_acceleration.y = msg.linear_acceleration.z = 0.0
        msg.linear_acceleration_covariance[0] = -1.0  # REP 145: not provided
        pub.publish(msg)

    node.create_subscription(Imu, TRUTH_IMU, relay, INPUT_QOS)
    return node


def run_chains(
    options: ChainOptions, *, progress: Callable[[str], None] | None = None
) -> Comparison:
    """Run the chains for the script's length; their errors against the truth."""
    try:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import Imu

        from ._ahrs_filter_node import AhrsFilterNode
        from ._gaussian_imu_node import GaussianImuNode
        from ._gyro_sim_node import GyroSimNode
        from ._robot_common import quaternion_of, stamp_ns_of, vector_of
        from ._truth_imu_node import TruthImuNode

        # The recorder must not lose what it scores: reliable and deep (the publishers are
        # reliable); the filters themselves take the gyro with SensorDataQoS.
        _RECORD_QOS = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=2000, reliability=ReliabilityPolicy.RELIABLE
        )
    except ImportError as exc:
        raise RunError(f"`cberb ahrs` needs rclpy ({exc}); run `make setup` first") from None
    from ..robot.baseline import matched_gaussian_noise

    say = progress or (lambda _text: None)
    gyro_values = {**gyro_defaults(), **PRODUCT_GYRO, **dict(options.gyro_sim)}
    arw = cberb_arw_rad_s_per_sqrt_hz(gyro_values)
    gaussian = options.gaussian or matched_gaussian_noise(options.rate_hz, gyro_values)
    records: dict[str, ChainRecord] = {}
    for name in options.chains:
        records[name] = ChainRecord(name, _LABELS[name], arw_rad_s_per_sqrt_hz=arw)
    reason = cberb_chain_support()
    for name in _CBERB_CHAINS:
        if name in records and reason:
            records[name].available = False
            records[name].reason = reason

    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Any] = []
    executor = SingleThreadedExecutor(context=context)

    def add(node: Any) -> Any:
        nodes.append(node)
        executor.add_node(node)
        return node

    def kwargs(namespace: str, params: Mapping[str, Any], truth: str = TRUTH_IMU) -> dict[str, Any]:
        return {
            "context": context,
            "namespace": namespace,
            "parameter_overrides": [Parameter(k, value=v) for k, v in params.items()],
            "cli_args": ["--ros-args", "-r", f"truth/imu:={truth}"],
        }

    live = [n for n in options.chains if records[n].available]
    try:
        truth = add(
            TruthImuNode(
                **kwargs(
                    "/",
                    {
                        "publish_rate": options.rate_hz,
                        "trajectory_duration": options.duration_s,
                        "start_subscribers": 1 + 2 * len(live),
                    },
                )
            )
        )
        gaussian_node = None
        filters = {}
        for name in live:
            ns = f"/{name}"
            if name in ("gaussian", "ideal"):
                noise = gaussian if name == "gaussian" else GaussianGyroNoise()
                gaussian_node = add(
                    GaussianImuNode(
                        **kwargs(
                            ns,
                            {
                                "stddev": noise.stddev_rad_s,
                                "bias_mean": noise.bias_mean_rad_s,
                                "bias_stddev": noise.bias_stddev_rad_s,
                                "dynamic_bias_stddev": (noise.dynamic_bias_stddev_rad_s_per_sqrt_s),
                                "dynamic_bias_correlation_time": (
                                    noise.dynamic_bias_correlation_time_s
                                ),
                                "seed": options.seed,
                            },
                        )
                    )
                )
                records[name].bias_rad_s = gaussian_node.gyro.turn_on_bias_rad_s
                records[name].arw_rad_s_per_sqrt_hz = noise.stddev_rad_s / np.sqrt(options.rate_hz)
                records[name].gyro = {
                    "stddev_rad_s": noise.stddev_rad_s,
                    "bias_mean_rad_s": noise.bias_mean_rad_s,
                    "bias_stddev_rad_s": noise.bias_stddev_rad_s,
                    "dynamic_bias_stddev_rad_s_per_sqrt_s": (
                        noise.dynamic_bias_stddev_rad_s_per_sqrt_s
                    ),
                    "dynamic_bias_correlation_time_s": noise.dynamic_bias_correlation_time_s,
                    "turn_on_bias_rad_s": [float(b) for b in gaussian_node.gyro.turn_on_bias_rad_s],
                    "arw_rad_s_per_sqrt_hz": records[name].arw_rad_s_per_sqrt_hz,
                }
            else:
                params = {
                    **PRODUCT_GYRO,
                    **dict(options.gyro_sim),
                    "input": "imu",
                    "sensitive_axis": "xyz",
                    "publish_rate": options.rate_hz,
                    "seed": options.seed,
                }
                source = TRUTH_IMU
                if name == "cberb_no_g":
                    source = f"{ns}/truth/imu_rate_only"
                    add(_rate_only_relay(context, ns, source))
                add(GyroSimNode(**kwargs(ns, params, source)))
                at_rest = truth.trajectory.at([0.0]).specific_force_m_s2[0]
                records[name].gyro = {
                    "arw_rad_s_per_sqrt_hz": arw,
                    "settings": params,
                    "acceleration_input": name == "cberb",
                    # |rate error| at the static start: the acceleration's dead band
                    "predicted_rest_error_rad_s": (
                        cberb_rest_error_rad_s(at_rest, gyro_values)
                        if name == "cberb"
                        else [0.0, 0.0, 0.0]
                    ),
                }
            filters[name] = add(AhrsFilterNode(**kwargs(ns, {"gain": options.gain})))
        recorder = add(Node("cberb_ahrs_recorder", context=context))
        truth_stamps: list[int] = []
        truth_q: list[np.ndarray] = []
        truth_w: list[np.ndarray] = []

        def on_truth(msg: Imu) -> None:
            truth_stamps.append(stamp_ns_of(msg))
            truth_q.append(quaternion_of(msg.orientation))
            truth_w.append(vector_of(msg.angular_velocity))

        recorder.create_subscription(Imu, TRUTH_IMU, on_truth, _RECORD_QOS)
        for name in live:
            rec = records[name]

            def on_estimate(msg: Imu, rec: ChainRecord = rec) -> None:
                rec.stamp_ns.append(stamp_ns_of(msg))
                rec.orientation.append(quaternion_of(msg.orientation))

            def on_gyro(msg: Imu, rec: ChainRecord = rec) -> None:
                rec.gyro_stamp_ns.append(stamp_ns_of(msg))
                rec.gyro_rate_rad_s.append(vector_of(msg.angular_velocity))

            recorder.create_subscription(Imu, f"/{name}/imu/data", on_estimate, _RECORD_QOS)
            recorder.create_subscription(Imu, f"/{name}/imu/data_raw", on_gyro, _RECORD_QOS)

        def spin_until(done: Callable[[], bool], timeout_s: float) -> bool:
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline and context.ok():
                if done():
                    return True
                executor.spin_once(timeout_sec=_SPIN_S)
            return done()

        say(f"waiting for {len(live)} chain(s) to connect")
        if not spin_until(lambda: truth.motion_start_ns is not None, options.startup_timeout_s):
            raise RunError(
                f"the chains did not connect to {TRUTH_IMU} within {options.startup_timeout_s:g} s"
            )
        say(f"running the {options.duration_s:g} s trajectory")
        start = truth.motion_start_ns
        end_ns = start + round(options.duration_s * NS_PER_S)
        ok = spin_until(
            lambda: (
                all(records[n].stamp_ns and records[n].stamp_ns[-1] >= end_ns for n in live)
                and bool(truth_stamps)
                and truth_stamps[-1] >= end_ns
            ),
            options.duration_s + options.startup_timeout_s,
        )
        for name in live:
            records[name].counts = dict(filters[name].counts)
            if not records[name].stamp_ns:
                records[name].available = False
                records[name].reason = "its filter published nothing"
        if not ok and not any(records[n].stamp_ns for n in live):
            raise RunError("no attitude estimate arrived before the deadline")
        motion_start = int(start)
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    return compare(
        truth.trajectory,
        truth_stamps,
        truth_q,
        list(records.values()),
        truth_w,
        motion_start_ns=motion_start,
        rate_hz=options.rate_hz,
        gain=options.gain,
    )

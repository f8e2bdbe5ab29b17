"""Offline simulation: gyro_sim's measurement model written straight into a bag, no DDS.

``simulate_bag`` runs ``FmGyroSimulator.simulate`` (the model ``gyro_sim`` steps one sample
at a time) over a rate profile in blocks and writes the topics a live system records:

==========================  =========================================  ======================
topic                       type                                       content
==========================  =========================================  ======================
``/spin_rate_cmd``          geometry_msgs/msg/Vector3Stamped            commanded rate, rad/s,
                                                                       on the sensitive axis
``/spin_rate_applied``      geometry_msgs/msg/Vector3Stamped            the rate applied (the
                                                                       command clamped to the
                                                                       stable range), 0 on the
                                                                       other axes
``/modal_frequencies``      geometry_msgs/msg/Vector3Stamped            x lower Hz, y upper Hz,
                                                                       z whirl sign
``/imu/data_raw``           sensor_msgs/msg/Imu                         gyro_sim's own estimate
``/rate_estimate``          sensor_msgs/msg/Imu                         what rate_estimator
                                                                       publishes for the pair
``/diagnostics``            diagnostic_msgs/msg/DiagnosticArray         1 Hz, ``diagnose()``
==========================  =========================================  ======================

Samples sit on gyro_sim's grid: period ``round(1e9 / rate)`` ns from ``start_ns``; the
profile time of sample k is ``k * period / 1e9`` s. For one seed the frequencies are the
same bit for bit however the run is split into blocks. The fixed-layout messages are
encoded in bulk (``cdr.encode_*``); only the 1 Hz diagnostics go through the typestore.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.cdr import encode_imu, encode_temperature, encode_vector3_stamped, typestore
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.mcap_writer import DEFAULT_CHUNK_SIZE_BYTES
from cberb_ros.bags.metadata import RELIABLE_QOS
from cberb_ros.bags.writer import BagWriter
from cberb_ros.interfaces import (
    DIAGNOSTICS,
    GYRO_SIM_NODE,
    GYRO_STATUS_SUFFIX,
    HARDWARE_ID,
    IMU_DATA_RAW,
    IMU_TEMPERATURE,
    MODAL_FREQUENCIES,
    NS_PER_S,
    RATE_ESTIMATE,
    RECORDED_TOPICS,
    SPIN_RATE_APPLIED,
    SPIN_RATE_CMD,
    TOPIC_TYPES,
    UNMEASURED_VARIANCE,
    kelvin_to_celsius,
    period_ns,
    status_name,
)
from cberb_ros.sensor.diagnostics import diagnose, error_budget_values, gyro_sim_values
from cberb_ros.sensor.estimation import RateEstimator
from cberb_ros.sensor.measurement import FmGyroSimulator, Measurement

DEFAULT_START_NS = 1_700_000_000 * NS_PER_S
"""Stamp of the first sample unless told otherwise: fixed, so a bag is reproducible."""
DEFAULT_BLOCK = 65_536
_SLICE = 4096  # samples per topic written in turn
MAX_SAMPLES = 200_000_000
# The status name gyro_sim publishes from the root namespace.
DIAGNOSTIC_NAME = status_name(GYRO_SIM_NODE, GYRO_STATUS_SUFFIX)

Progress = Callable[[int], None]
"""Called with the number of samples just written."""


@dataclass(frozen=True)
class SimulationResult:
    """What ``simulate_bag`` wrote."""

    path: Path
    samples: int
    messages_per_topic: dict[str, int]
    clamped_samples: int
    invalid_samples: int
    elapsed_s: float

    @property
    def message_count(self) -> int:
        """Messages over all topics."""
        return sum(self.messages_per_topic.values())


def sample_count(duration_s: float, rate_hz: float) -> int:
    """Samples in ``duration_s`` at ``rate_hz`` (sample 0 at t = 0, none at t = duration).

    Raises:
        BagError: A duration that is not positive and finite, or too many samples.
    """
    if not (np.isfinite(duration_s) and duration_s > 0):
        msg = f"duration {duration_s!r} s; allowed: a finite duration > 0"
        raise BagError(msg)
    n = int(np.ceil(duration_s * NS_PER_S / period_ns(rate_hz) - 1e-9))
    if n > MAX_SAMPLES:
        msg = f"{n} samples ({duration_s:g} s at {rate_hz:g} Hz); allowed: at most {MAX_SAMPLES}"
        raise BagError(msg)
    return max(n, 1)


def commanded_rates(config: GyroConfig, first: int, count: int) -> npt.NDArray[np.float64]:
    """The profile at samples ``first .. first + count - 1`` (rad/s)."""
    k = np.arange(first, first + count, dtype=np.int64)
    t_s = (k * period_ns(config.publish_rate)) / NS_PER_S
    return config.profile(t_s)


def make_simulator(config: GyroConfig) -> FmGyroSimulator:
    """The simulator gyro_sim builds for this configuration (same seed, same stream)."""
    fs = NS_PER_S / period_ns(config.publish_rate)
    return FmGyroSimulator(
        config.operating_point(),
        config.noise,
        sample_rate_hz=fs,
        seed=config.seed,
        thermal=config.thermal,
        temperature=config.temperature,
        sensitive_axis=config.sensitive_axis,
    )


def estimator_for(config: GyroConfig) -> RateEstimator:
    """The estimator rate_estimator builds for this configuration."""
    return RateEstimator(
        config.operating_point(),
        config.noise,
        temperature_k=config.temperature.temperature_k,
        thermal=config.thermal,
        compensation=config.temperature.temperature_compensation,
    )


class _Encoder:
    """Bulk payloads of the fixed-layout topics for one configuration."""

    def __init__(self, config: GyroConfig) -> None:
        self.frame_id = config.frame_id
        self.temperature_variance = config.temperature.temperature_sensor_noise_k**2
        self.axis = config.axis_index
        self.estimator = estimator_for(config)

    def vector_on_axis(self, stamps: npt.NDArray[np.int64], value: npt.NDArray[np.float64]) -> Any:
        xyz = np.zeros((stamps.size, 3))
        xyz[:, self.axis] = value
        return encode_vector3_stamped(stamps, self.frame_id, xyz)

    def temperature(self, stamps: npt.NDArray[np.int64], m: Measurement) -> Any:
        sensed = m.temperature_k if m.temperature_k is not None else np.full(stamps.size, 300.0)
        return encode_temperature(
            stamps, self.frame_id, kelvin_to_celsius(sensed), self.temperature_variance
        )

    def frequencies(self, stamps: npt.NDArray[np.int64], m: Measurement) -> Any:
        xyz = np.column_stack([m.lower_hz, m.upper_hz, m.whirl.astype(np.float64)])
        return encode_vector3_stamped(stamps, self.frame_id, xyz)

    def imu(
        self,
        stamps: npt.NDArray[np.int64],
        rate: npt.NDArray[np.float64],
        variance: npt.NDArray[np.float64],
    ) -> Any:
        n = stamps.size
        orientation = np.zeros((n, 4))
        orientation[:, 3] = 1.0
        not_provided = np.zeros((n, 9))
        not_provided[:, 0] = -1.0
        av = np.zeros((n, 3))
        av[:, self.axis] = rate
        av_cov = np.zeros((n, 9))
        av_cov[:, [0, 4, 8]] = UNMEASURED_VARIANCE
        av_cov[:, 4 * self.axis] = variance
        return encode_imu(
            stamps,
            self.frame_id,
            orientation,
            not_provided,
            av,
            av_cov,
            np.zeros((n, 3)),
            not_provided,
        )


def _diagnostics_payload(
    config: GyroConfig,
    stamp_ns: int,
    *,
    rate_rad_s: float,
    command_rad_s: float,
    estimate_rad_s: float,
    temperature_k: float,
    counts: dict[str, int],
    totals: dict[str, int],
) -> bytes:
    op = config.operating_point()
    d = diagnose(
        op,
        rate_rad_s,
        noise=config.noise,
        mode_match=config.mode_match,
        clamped=counts["clamped"] > 0,
        invalid_estimates=counts["invalid"],
        extra=[
            *gyro_sim_values(
                rate_source=f"profile {config.profile.kind}",
                command_rad_s=command_rad_s,
                estimate_rad_s=estimate_rad_s,
                sensitive_axis=config.sensitive_axis,
                frame_id=config.frame_id,
                publish_rate_hz=NS_PER_S / period_ns(config.publish_rate),
                published=totals["published"],
                dropped_total=0,
                invalid_total=totals["invalid"],
                clamped_total=totals["clamped"],
                resyncs=0,
                temperature_k=temperature_k,
                rate_input=config.rate_input,
                truth_timeout_s=config.truth_timeout_s,
            ),
            *error_budget_values(
                config.operating_point(), config.noise, config.thermal, config.temperature
            ),
            ("simulated_by", "cberb simulate"),
        ],
    )
    store = typestore()
    t = store.types
    status = t["diagnostic_msgs/msg/DiagnosticStatus"](
        level=int(d.level),
        name=DIAGNOSTIC_NAME,
        message=d.message,
        hardware_id=HARDWARE_ID,
        values=[t["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in d.values],
    )
    sec, nsec = divmod(int(stamp_ns), NS_PER_S)
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=""
    )
    msg = t["diagnostic_msgs/msg/DiagnosticArray"](header=header, status=[status])
    return bytes(store.serialize_cdr(msg, "diagnostic_msgs/msg/DiagnosticArray"))


def simulate_bag(
    output: str | Path,
    config: GyroConfig,
    *,
    duration_s: float,
    start_ns: int = DEFAULT_START_NS,
    block: int = DEFAULT_BLOCK,
    chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
    progress: Progress | None = None,
) -> SimulationResult:
    """Simulate ``duration_s`` of the gyroscope into a new bag directory ``output``.

    Args:
        output: Bag directory to create; it must not exist.
        config: Operating point, noise, publish rate, seed and profile.
        duration_s: Simulated time, s.
        start_ns: Header stamp (and log time) of the first sample.
        block: Samples simulated and written per batch.
        chunk_size_bytes: MCAP chunk size.
        progress: Called after each block with the samples it held.

    Raises:
        BagError: ``output`` exists, or a bad duration.
        PullInError, ParameterError: The configuration is not a valid operating point.
    """
    t_start = time.perf_counter()
    n = sample_count(duration_s, config.publish_rate)
    period = period_ns(config.publish_rate)
    sim = make_simulator(config)  # validates the operating point before the bag exists
    enc = _Encoder(config)
    if block < 1:
        msg = f"block {block}; allowed: >= 1 sample"
        raise BagError(msg)
    topics = RECORDED_TOPICS
    counts = dict.fromkeys(topics, 0)
    clamped_total = invalid_total = 0
    with BagWriter(output, chunk_size_bytes=chunk_size_bytes) as bag:
        for key, value in config.custom_data().items():
            bag.set_custom_data(key, value)
        for topic in topics:
            bag.add_topic(topic, TOPIC_TYPES[topic], qos=[RELIABLE_QOS])
        diag_counts = {"clamped": 0, "invalid": 0}
        totals = {"published": 0, "invalid": 0, "clamped": 0}
        next_diag_ns = start_ns + NS_PER_S
        for first in range(0, n, block):
            count = min(block, n - first)
            stamps = start_ns + np.arange(first, first + count, dtype=np.int64) * period
            cmd = commanded_rates(config, first, count)
            m = sim.simulate(cmd)
            ok = m.valid
            est_ok = m.rate_estimate_rad_s[ok]
            stamps_ok = stamps[ok]
            payloads = {
                SPIN_RATE_CMD: enc.vector_on_axis(stamps, cmd),
                SPIN_RATE_APPLIED: enc.vector_on_axis(stamps, m.rate_rad_s),
                MODAL_FREQUENCIES: enc.frequencies(stamps, m),
                IMU_DATA_RAW: enc.imu(stamps_ok, est_ok, m.rate_variance[ok]),
                IMU_TEMPERATURE: enc.temperature(stamps, m),
                # rate_estimator's own variance: from the measured pair, not the true one.
                RATE_ESTIMATE: enc.imu(
                    stamps_ok,
                    est_ok,
                    enc.estimator.variance_from_pair(m.lower_hz[ok], m.upper_hz[ok]),
                ),
            }
            # Interleave the topics in slices of time, as a recorder would: a bag cut short
            # then holds every topic up to about the same stamp.
            cut = np.searchsorted(stamps_ok, stamps[::_SLICE])
            bounds = [*range(0, count, _SLICE), count]
            for j in range(len(bounds) - 1):
                a, b = bounds[j], bounds[j + 1]
                a_ok, b_ok = int(cut[j]), int(cut[j + 1]) if j + 1 < len(cut) else stamps_ok.size
                for topic in (SPIN_RATE_CMD, MODAL_FREQUENCIES, SPIN_RATE_APPLIED, IMU_TEMPERATURE):
                    bag.write_many(topic, stamps[a:b], payloads[topic][a:b])
                if b_ok > a_ok:
                    for topic in (IMU_DATA_RAW, RATE_ESTIMATE):
                        bag.write_many(topic, stamps_ok[a_ok:b_ok], payloads[topic][a_ok:b_ok])
            counts[SPIN_RATE_CMD] += count
            counts[SPIN_RATE_APPLIED] += count
            counts[MODAL_FREQUENCIES] += count
            counts[IMU_TEMPERATURE] += count
            counts[IMU_DATA_RAW] += int(ok.sum())
            counts[RATE_ESTIMATE] += int(ok.sum())
            clamped_total += int(m.clamped.sum())
            invalid_total += int((~ok).sum())
            # Diagnostics once per second of stamps, from the samples up to that second.
            edges = stamps[-1] >= next_diag_ns
            pos = 0
            while edges:
                upto = int(np.searchsorted(stamps, next_diag_ns, side="right"))
                seg = slice(pos, upto)
                diag_counts["clamped"] += int(m.clamped[seg].sum())
                diag_counts["invalid"] += int((~ok[seg]).sum())
                totals["clamped"] += int(m.clamped[seg].sum())
                totals["invalid"] += int((~ok[seg]).sum())
                totals["published"] += int(ok[seg].sum())
                last = upto - 1
                if last >= 0:
                    payload = _diagnostics_payload(
                        config,
                        next_diag_ns,
                        rate_rad_s=float(m.rate_rad_s[last]),
                        command_rad_s=float(cmd[last]),
                        estimate_rad_s=float(m.rate_estimate_rad_s[last]),
                        temperature_k=300.0
                        if m.temperature_k is None
                        else float(m.temperature_k[last]),
                        counts=diag_counts,
                        totals=totals,
                    )
                    bag.write(DIAGNOSTICS, next_diag_ns, payload)
                    counts[DIAGNOSTICS] += 1
                diag_counts = {"clamped": 0, "invalid": 0}
                pos = upto
                next_diag_ns += NS_PER_S
                edges = stamps[-1] >= next_diag_ns
            totals["clamped"] += int(m.clamped[pos:].sum())
            totals["invalid"] += int((~ok[pos:]).sum())
            totals["published"] += int(ok[pos:].sum())
            diag_counts["clamped"] += int(m.clamped[pos:].sum())
            diag_counts["invalid"] += int((~ok[pos:]).sum())
            if progress is not None:
                progress(count)
    return SimulationResult(
        path=Path(output),
        samples=n,
        messages_per_topic=counts,
        clamped_samples=clamped_total,
        invalid_samples=invalid_total,
        elapsed_s=time.perf_counter() - t_start,
    )


__all__ = [
    "DEFAULT_START_NS",
    "SimulationResult",
    "commanded_rates",
    "make_simulator",
    "sample_count",
    "simulate_bag",
]

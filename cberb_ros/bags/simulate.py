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

With ``sensitive_axis`` xyz (``sensor.three_axis``) the profile turns the body about every
axis at once (``/spin_rate_cmd`` carries it on x, y and z), ``/modal_frequencies`` is
replaced by ``/modal_frequencies/x``, ``/y`` and ``/z`` (one gyro each, same layout), and
``/spin_rate_applied`` carries what each gyro applied on its own axis (after the
misalignment, clamped), and both Imu topics carry the three rates with their own
variances (an axis whose pair has no
rate: 0 rad/s with the unmeasured variance; no Imu where no axis has one), as gyro_sim does.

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
from cberb_ros.bags.mcap_records import MESSAGE_HEAD
from cberb_ros.bags.mcap_writer import DEFAULT_CHUNK_DURATION_NS, DEFAULT_CHUNK_SIZE_BYTES
from cberb_ros.bags.metadata import RELIABLE_QOS
from cberb_ros.bags.payloads import as_matrix
from cberb_ros.bags.writer import BagWriter
from cberb_ros.interfaces import (
    AXES,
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
    axis_frequencies_topic,
    kelvin_to_celsius,
    period_ns,
    status_name,
)
from cberb_ros.model.reduced import OperatingPoint
from cberb_ros.sensor.diagnostics import (
    Diagnosis,
    diagnose,
    diagnose_axes,
    error_budget_values,
    gyro_sim_values,
)
from cberb_ros.sensor.estimation import RateEstimator
from cberb_ros.sensor.measurement import FmGyroSimulator, Measurement
from cberb_ros.sensor.three_axis import ThreeAxisGyro

DEFAULT_START_NS = 1_700_000_000 * NS_PER_S
"""Stamp of the first sample unless told otherwise: fixed, so a bag is reproducible."""
DEFAULT_BLOCK = 65_536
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


def make_unit(config: GyroConfig) -> ThreeAxisGyro:
    """The three-axis unit gyro_sim builds for an ``xyz`` configuration (same seed, streams)."""
    fs = NS_PER_S / period_ns(config.publish_rate)
    return ThreeAxisGyro(
        config.axes_setup(),
        config.noise,
        sample_rate_hz=fs,
        seed=config.seed,
        thermal=config.thermal,
        temperature=config.temperature,
    )


def estimator_for(config: GyroConfig, op: OperatingPoint | None = None) -> RateEstimator:
    """The estimator rate_estimator builds for this configuration (or one gyro's ``op``)."""
    return RateEstimator(
        config.operating_point() if op is None else op,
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
        av = np.zeros((n, 3))
        av[:, self.axis] = rate
        av_cov = np.zeros((n, 9))
        av_cov[:, [0, 4, 8]] = UNMEASURED_VARIANCE
        av_cov[:, 4 * self.axis] = variance
        return self.imu_axes(stamps, av, av_cov)

    def imu_axes(
        self, stamps: npt.NDArray[np.int64], av: npt.NDArray[np.float64], av_cov: Any
    ) -> Any:
        """Imu payloads of given angular velocities (n, 3) and their covariances (n, 9)."""
        n = stamps.size
        orientation = np.zeros((n, 4))
        orientation[:, 3] = 1.0
        not_provided = np.zeros((n, 9))
        not_provided[:, 0] = -1.0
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


def _diagnosis(
    config: GyroConfig,
    rates_rad_s: tuple[float, ...],
    estimates_rad_s: tuple[float, ...],
    clamped: tuple[bool, ...],
    counts: dict[str, int],
    invalid_axes: tuple[int, ...],
    extra: list[tuple[str, str]],
) -> Diagnosis:
    """gyro_sim's status: one gyro's ``diagnose``, or the unit's ``diagnose_axes``."""
    if not config.three_axes:
        return diagnose(
            config.operating_point(),
            rates_rad_s[0],
            noise=config.noise,
            mode_match=config.mode_match,
            clamped=counts["clamped"] > 0,
            invalid_estimates=counts["invalid"],
            extra=extra,
        )
    setup = config.axes_setup()
    per_axis = [
        diagnose(
            op,
            rates_rad_s[i],
            noise=config.noise,
            mode_match=config.mode_match,
            clamped=clamped[i] and counts["clamped"] > 0,
            invalid_estimates=invalid_axes[i],
        )
        for i, op in enumerate(setup.ops)
    ]
    return diagnose_axes(per_axis, setup, estimates_rad_s=estimates_rad_s, extra=extra)


def _diagnostics_payload(
    config: GyroConfig,
    stamp_ns: int,
    *,
    rates_rad_s: tuple[float, ...],
    command_rad_s: float,
    estimates_rad_s: tuple[float, ...],
    clamped: tuple[bool, ...],
    temperature_k: float,
    counts: dict[str, int],
    invalid_axes: tuple[int, ...],
    totals: dict[str, int],
) -> bytes:
    op = config.axes_setup().ops[0] if config.three_axes else config.operating_point()
    estimate_rad_s = estimates_rad_s[0]
    d = _diagnosis(
        config,
        rates_rad_s,
        estimates_rad_s,
        clamped,
        counts,
        invalid_axes,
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
            *error_budget_values(op, config.noise, config.thermal, config.temperature),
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


@dataclass(frozen=True)
class _Block:
    """One block of samples, encoded, with what the diagnostics count."""

    every: dict[str, Any]  # topic -> payloads of every sample
    ok: npt.NDArray[np.bool_]  # an Imu was published for the sample
    ok_payloads: dict[str, Any]  # topic -> payloads of the published samples
    clamped: npt.NDArray[np.bool_]  # (n, axes)
    invalid: npt.NDArray[np.bool_]  # (n, axes): the pair has no rate
    rates: npt.NDArray[np.float64]  # (n, axes), applied
    estimates: npt.NDArray[np.float64]  # (n, axes)
    sensed_k: npt.NDArray[np.float64]


def _one_axis_block(
    sim: FmGyroSimulator, enc: _Encoder, stamps: npt.NDArray[np.int64], cmd: Any
) -> _Block:
    m = sim.simulate(cmd)
    ok = m.valid
    est_ok = m.rate_estimate_rad_s[ok]
    stamps_ok = stamps[ok]
    return _Block(
        every={
            SPIN_RATE_CMD: enc.vector_on_axis(stamps, cmd),
            MODAL_FREQUENCIES: enc.frequencies(stamps, m),
            SPIN_RATE_APPLIED: enc.vector_on_axis(stamps, m.rate_rad_s),
            IMU_TEMPERATURE: enc.temperature(stamps, m),
        },
        ok=ok,
        ok_payloads={
            IMU_DATA_RAW: enc.imu(stamps_ok, est_ok, m.rate_variance[ok]),
            # rate_estimator's own variance: from the measured pair, not the true one.
            RATE_ESTIMATE: enc.imu(
                stamps_ok,
                est_ok,
                enc.estimator.variance_from_pair(m.lower_hz[ok], m.upper_hz[ok]),
            ),
        },
        clamped=m.clamped[:, None],
        invalid=~m.valid[:, None],
        rates=m.rate_rad_s[:, None],
        estimates=m.rate_estimate_rad_s[:, None],
        sensed_k=m.temperature_k if m.temperature_k is not None else np.full(stamps.size, 300.0),
    )


def _three_axis_block(
    unit: ThreeAxisGyro,
    enc: _Encoder,
    estimators: list[RateEstimator],
    stamps: npt.NDArray[np.int64],
    cmd: Any,
) -> _Block:
    body = np.column_stack([cmd, cmd, cmd])
    ms = unit.simulate(body)
    valid = np.column_stack([m.valid for m in ms])
    ok = np.asarray(valid.any(axis=1))
    est = np.column_stack([np.where(m.valid, m.rate_estimate_rad_s, 0.0) for m in ms])[ok]
    own = np.zeros((int(ok.sum()), 9))
    online = np.zeros_like(own)
    for i, (m, e) in enumerate(zip(ms, estimators, strict=True)):
        v = valid[ok, i]
        own[:, 4 * i] = np.where(v, m.rate_variance[ok], UNMEASURED_VARIANCE)
        var = e.variance_from_pair(m.lower_hz[ok], m.upper_hz[ok])
        online[:, 4 * i] = np.where(v, var, UNMEASURED_VARIANCE)
    every = {SPIN_RATE_CMD: encode_vector3_stamped(stamps, enc.frame_id, body)}
    for a, m in zip(AXES, ms, strict=True):
        every[axis_frequencies_topic(a)] = enc.frequencies(stamps, m)
    # What each gyro applied, on its own axis (after the misalignment, clamped).
    applied = np.column_stack([m.rate_rad_s for m in ms])
    every[SPIN_RATE_APPLIED] = encode_vector3_stamped(stamps, enc.frame_id, applied)
    every[IMU_TEMPERATURE] = enc.temperature(stamps, ms[0])
    return _Block(
        every=every,
        ok=ok,
        ok_payloads={
            IMU_DATA_RAW: enc.imu_axes(stamps[ok], est, own),
            RATE_ESTIMATE: enc.imu_axes(stamps[ok], est, online),
        },
        clamped=np.column_stack([m.clamped for m in ms]),
        invalid=~valid,
        rates=np.column_stack([m.rate_rad_s for m in ms]),
        estimates=np.column_stack([m.rate_estimate_rad_s for m in ms]),
        sensed_k=ms[0].temperature_k
        if ms[0].temperature_k is not None
        else np.full(stamps.size, 300.0),
    )


def simulated_topics(config: GyroConfig) -> tuple[str, ...]:
    """The topics ``simulate_bag`` writes: the one-axis set, or the unit's."""
    if not config.three_axes:
        return RECORDED_TOPICS
    axes = tuple(axis_frequencies_topic(a) for a in AXES)
    return tuple(t for t in RECORDED_TOPICS if t != MODAL_FREQUENCIES) + axes


def _window_samples(
    b: _Block, period: int, chunk_size_bytes: int, chunk_duration_ns: int | None
) -> int:
    """Samples per chunk: every topic of that many samples fits one chunk's size and span.

    An eighth of the chunk size is left for the diagnostics message a window may hold, so
    the size limit never closes a chunk inside a window (which would make the chunks
    depend on how the blocks cut the windows).
    """
    per_sample = 0
    for payloads in (*b.every.values(), *b.ok_payloads.values()):
        matrix = as_matrix(payloads)
        size = matrix.shape[1] if matrix is not None else max(map(len, payloads), default=0)
        per_sample += MESSAGE_HEAD + size
    by_size = max(1, (chunk_size_bytes - chunk_size_bytes // 8) // max(per_sample, 1))
    by_time = max(1, chunk_duration_ns // period) if chunk_duration_ns is not None else by_size
    return min(by_size, by_time)


def _write_windows(
    bag: BagWriter,
    b: _Block,
    first: int,
    stamps: npt.NDArray[np.int64],
    diags: list[tuple[int, bytes]],
    window: int,
) -> None:
    """Write a block window by window: every topic of samples [k w, (k + 1) w), then the chunk
    closes. Windows are counted from the first sample of the run, so the chunks are the same
    whatever the block size; a diagnostics message (its stamp is one of the block's) goes into
    the window of its stamp."""
    count = stamps.size
    ok = b.ok
    index_ok = np.flatnonzero(ok)
    a = 0
    d = 0
    while a < count:
        e = min(count, (((first + a) // window) + 1) * window - first)
        for topic, payloads in b.every.items():
            bag.write_many(topic, stamps[a:e], payloads[a:e])
        a_ok, e_ok = np.searchsorted(index_ok, [a, e])
        if e_ok > a_ok:
            for topic in (IMU_DATA_RAW, RATE_ESTIMATE):
                bag.write_many(topic, stamps[index_ok[a_ok:e_ok]], b.ok_payloads[topic][a_ok:e_ok])
        while d < len(diags) and diags[d][0] <= stamps[e - 1]:
            bag.write(DIAGNOSTICS, *diags[d])
            d += 1
        if (first + e) % window == 0:
            bag.flush()
        a = e


def simulate_bag(
    output: str | Path,
    config: GyroConfig,
    *,
    duration_s: float,
    start_ns: int = DEFAULT_START_NS,
    block: int = DEFAULT_BLOCK,
    chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
    chunk_duration_ns: int | None = DEFAULT_CHUNK_DURATION_NS,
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
        chunk_duration_ns: Longest log-time span of one chunk (None: size alone). Each
            chunk holds every topic of its window of samples (``_write_windows``).
        progress: Called after each block with the samples it held.

    Raises:
        BagError: ``output`` exists, or a bad duration.
        PullInError, ParameterError: The configuration is not a valid operating point.
    """
    t_start = time.perf_counter()
    n = sample_count(duration_s, config.publish_rate)
    period = period_ns(config.publish_rate)
    # Both validate the operating point(s) before the bag exists.
    enc = _Encoder(config)
    run: Callable[[npt.NDArray[np.int64], Any], _Block]
    if config.three_axes:
        unit = make_unit(config)
        estimators = [estimator_for(config, op) for op in unit.setup.ops]
        run = lambda stamps, cmd: _three_axis_block(unit, enc, estimators, stamps, cmd)  # noqa: E731
    else:
        sim = make_simulator(config)
        run = lambda stamps, cmd: _one_axis_block(sim, enc, stamps, cmd)  # noqa: E731
    if block < 1:
        msg = f"block {block}; allowed: >= 1 sample"
        raise BagError(msg)
    topics = simulated_topics(config)
    counts = dict.fromkeys(topics, 0)
    clamped_total = invalid_total = 0
    window: int | None = None  # samples per chunk, fixed by the first block
    with BagWriter(
        output, chunk_size_bytes=chunk_size_bytes, chunk_duration_ns=chunk_duration_ns
    ) as bag:
        for key, value in config.custom_data().items():
            bag.set_custom_data(key, value)
        for topic in topics:
            bag.add_topic(topic, TOPIC_TYPES[topic], qos=[RELIABLE_QOS])
        diag_counts = {"clamped": 0, "invalid": 0}
        width = 3 if config.three_axes else 1
        diag_axes = np.zeros(width, dtype=np.int64)
        totals = {"published": 0, "invalid": 0, "clamped": 0}
        next_diag_ns = start_ns + NS_PER_S
        for first in range(0, n, block):
            count = min(block, n - first)
            stamps = start_ns + np.arange(first, first + count, dtype=np.int64) * period
            cmd = commanded_rates(config, first, count)
            b = run(stamps, cmd)
            ok = b.ok
            clamped = np.asarray(b.clamped.any(axis=1))
            invalid = np.asarray(b.invalid.any(axis=1))
            if window is None:
                window = _window_samples(b, period, chunk_size_bytes, chunk_duration_ns)
            diags: list[tuple[int, bytes]] = []
            for topic in b.every:
                counts[topic] += count
            counts[IMU_DATA_RAW] += int(ok.sum())
            counts[RATE_ESTIMATE] += int(ok.sum())
            clamped_total += int(clamped.sum())
            invalid_total += int(invalid.sum())
            # Diagnostics once per second of stamps, from the samples up to that second.
            edges = stamps[-1] >= next_diag_ns
            pos = 0
            while edges:
                upto = int(np.searchsorted(stamps, next_diag_ns, side="right"))
                seg = slice(pos, upto)
                diag_counts["clamped"] += int(clamped[seg].sum())
                diag_counts["invalid"] += int(invalid[seg].sum())
                diag_axes += b.invalid[seg].sum(axis=0)
                totals["clamped"] += int(clamped[seg].sum())
                totals["invalid"] += int(invalid[seg].sum())
                totals["published"] += int(ok[seg].sum())
                last = upto - 1
                if last >= 0:
                    payload = _diagnostics_payload(
                        config,
                        next_diag_ns,
                        rates_rad_s=tuple(float(r) for r in b.rates[last]),
                        command_rad_s=float(cmd[last]),
                        estimates_rad_s=tuple(float(r) for r in b.estimates[last]),
                        clamped=tuple(bool(c) for c in b.clamped[last]),
                        temperature_k=float(b.sensed_k[last]),
                        counts=diag_counts,
                        invalid_axes=tuple(int(k) for k in diag_axes),
                        totals=totals,
                    )
                    diags.append((next_diag_ns, payload))
                    counts[DIAGNOSTICS] += 1
                diag_counts = {"clamped": 0, "invalid": 0}
                diag_axes = np.zeros(width, dtype=np.int64)
                pos = upto
                next_diag_ns += NS_PER_S
                edges = stamps[-1] >= next_diag_ns
            totals["clamped"] += int(clamped[pos:].sum())
            totals["invalid"] += int(invalid[pos:].sum())
            totals["published"] += int(ok[pos:].sum())
            diag_counts["clamped"] += int(clamped[pos:].sum())
            diag_counts["invalid"] += int(invalid[pos:].sum())
            diag_axes += b.invalid[pos:].sum(axis=0)
            _write_windows(bag, b, first, stamps, diags, window)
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
    "make_unit",
    "simulated_topics",
    "sample_count",
    "simulate_bag",
]

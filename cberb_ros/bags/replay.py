"""Offline replay of a gyro bag: invert the recorded frequencies, compare, score (ROS-free).

``replay_bag`` reads ``/modal_frequencies`` and runs the inversion rate_estimator runs
(``RateEstimator.estimate``, i.e. ``invert_rate_unchecked``) over all of it at once, at the
operating point the bag carries (``GyroConfig.from_custom_data``). It then compares:

* the offline estimate with each recorded online estimate (``/rate_estimate`` and
  ``/imu/data_raw``, matched by header stamp): same code path, so they must be identical;
* both with the commanded rate: ``/spin_rate_cmd`` held from one command to the next
  (by header stamp), or else the bag's built-in profile, its start fitted to the estimate;
* latencies from stamps, and the Allan deviation of the rate error (allantools).

A truncated bag is replayed as far as it can be read; the result says how much.
The JSON layout of :meth:`ReplayResult.as_dict` is documented in docs/bags.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.cdr import decode_imu, decode_vector3_stamped
from cberb_ros.bags.config import (
    DIAGNOSTICS,
    GYRO_TOPICS,
    IMU_DATA_RAW,
    MODAL_FREQUENCIES,
    RATE_ESTIMATE,
    SPIN_RATE_CMD,
    TOPIC_TYPES,
    GyroConfig,
    operating_point_summary,
)
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.reader import BagReader
from cberb_ros.sensor.estimation import RateEstimator
from cberb_ros.sensor.operating import max_rate_rad_s

NS_PER_S = 1_000_000_000
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
ONLINE_TOPICS = (RATE_ESTIMATE, IMU_DATA_RAW)
# The tracking lag is searched up to this long (and a quarter of the record).
MAX_LAG_S = 1.0


@dataclass(frozen=True)
class Series:
    """A rate signal on header stamps."""

    stamp_ns: IntArray
    rate_rad_s: FloatArray
    log_time_ns: IntArray


@dataclass
class ReplayResult:
    """Outcome of :func:`replay_bag`; ``as_dict`` is the ``cberb replay --json`` object."""

    path: Path
    config: GyroConfig
    topics: dict[str, int]
    truncated: bool
    truncation: list[str]
    recovered_message_count: int
    t0_ns: int
    offline: Series
    valid: npt.NDArray[np.bool_]
    online: dict[str, Series]
    online_topic: str | None
    command: FloatArray | None
    command_source: str
    metrics: dict[str, Any] = field(default_factory=dict)
    messages_read: int = 0
    elapsed_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no arrays of samples, except the Allan curve)."""
        out: dict[str, Any] = {
            "bag": str(self.path),
            "source": self.config.source,
            "seed": self.config.seed,
            "profile": self.config.profile.kind,
            "publish_rate_hz": self.config.publish_rate,
            "sensitive_axis": self.config.sensitive_axis,
            "operating_point": operating_point_summary(self.config.operating_point()),
            "topics": dict(self.topics),
            "truncated": self.truncated,
            "truncation": list(self.truncation),
            "recovered_message_count": self.recovered_message_count,
            "samples": int(self.offline.stamp_ns.size),
            "valid_samples": int(self.valid.sum()),
            "duration_s": _duration_s(self.offline.stamp_ns),
            "online_topic": self.online_topic,
            "command_source": self.command_source,
        }
        out.update(self.metrics)
        out["messages_read"] = self.messages_read
        out["elapsed_s"] = self.elapsed_s
        out["messages_per_s"] = self.messages_read / self.elapsed_s if self.elapsed_s > 0 else None
        return out


# --- pieces -----------------------------------------------------------------------------


def _duration_s(stamps: IntArray) -> float:
    return float(stamps[-1] - stamps[0]) / NS_PER_S if stamps.size > 1 else 0.0


def _find_topic(topics: dict[str, Any], name: str) -> str | None:
    """``name`` itself, or the one topic ending in it (a namespaced node)."""
    if name in topics:
        return name
    matches = [t for t in topics if t.endswith(name)]
    return matches[0] if len(matches) == 1 else None


def error_stats(estimate: FloatArray, reference: FloatArray) -> dict[str, Any]:
    """RMS, bias, standard deviation, maximum and scale-factor error of ``estimate``.

    The scale-factor error is ``k - 1`` of the least-squares fit ``estimate = k ref + b``;
    when the reference does not vary (a constant command) it is ``mean(estimate) / ref - 1``
    (None at zero rate), and then it includes the bias.
    """
    ok = np.isfinite(estimate) & np.isfinite(reference)
    e = estimate[ok] - reference[ok]
    n = int(e.size)
    if n == 0:
        return {
            "n": 0,
            "rms_rad_s": None,
            "bias_rad_s": None,
            "std_rad_s": None,
            "max_abs_error_rad_s": None,
            "scale_factor_error": None,
        }
    ref = reference[ok]
    est = estimate[ok]
    ref_c = ref - ref.mean()
    var = float(np.dot(ref_c, ref_c))
    scale: float | None
    if var > 1e-12 * n * max(1.0, float(np.abs(ref).max()) ** 2):
        scale = float(np.dot(ref_c, est - est.mean()) / var) - 1.0
    elif abs(float(ref.mean())) > 0:
        scale = float(est.mean() / ref.mean()) - 1.0
    else:
        scale = None
    return {
        "n": n,
        "rms_rad_s": float(np.sqrt(np.mean(e * e))),
        "bias_rad_s": float(e.mean()),
        "std_rad_s": float(e.std()),
        "max_abs_error_rad_s": float(np.abs(e).max()),
        "scale_factor_error": scale,
    }


def _latency_stats(delay_ns: IntArray) -> dict[str, Any] | None:
    if delay_ns.size == 0:
        return None
    d = delay_ns.astype(np.float64) / NS_PER_S
    return {
        "n": int(d.size),
        "mean_s": float(d.mean()),
        "median_s": float(np.median(d)),
        "p99_s": float(np.percentile(d, 99)),
        "max_s": float(d.max()),
    }


def tracking_lag_s(command: FloatArray, estimate: FloatArray, period_s: float) -> float | None:
    """Delay of the estimate behind the command (s): the shift with the least mean square.

    Mean of (estimate[i] - command[i - k])^2 over the overlap, for k = 0 .. min(MAX_LAG_S,
    a quarter of the record) samples (cross-correlation by FFT), refined by a parabola
    through the three best shifts. None when the command does not vary or is too short.
    """
    ok = np.isfinite(command) & np.isfinite(estimate)
    c = command[ok]
    e = estimate[ok]
    n = c.size
    if n < 16 or float(np.ptp(c)) <= 1e-12 * max(1.0, float(np.abs(c).max())):
        return None
    max_lag = max(2, int(min(MAX_LAG_S / period_s, n // 4)))
    size = 1 << math.ceil(math.log2(2 * n))
    xc = np.fft.irfft(np.fft.rfft(e, size) * np.conj(np.fft.rfft(c, size)), size)[: max_lag + 1]
    k = np.arange(max_lag + 1)
    e2 = np.concatenate([[0.0], np.cumsum(e * e)])
    c2 = np.concatenate([[0.0], np.cumsum(c * c)])
    mse = ((e2[n] - e2[k]) + c2[n - k] - 2.0 * xc) / (n - k)
    best = int(np.argmin(mse))
    frac = 0.0
    if 0 < best < max_lag:
        y0, y1, y2 = mse[best - 1], mse[best], mse[best + 1]
        den = y0 - 2 * y1 + y2
        frac = float(0.5 * (y0 - y2) / den) if den > 0 else 0.0
    return (best + frac) * period_s


def allan_deviation(error: FloatArray, rate_hz: float) -> dict[str, Any] | None:
    """Overlapping Allan deviation (octave taus) of a rate error sampled at ``rate_hz``."""
    import allantools

    e = error[np.isfinite(error)]
    if e.size < 8:
        return None
    taus, adev, _err, count = allantools.oadev(e, rate=rate_hz, data_type="freq", taus="octave")
    return {
        "tau_s": [float(t) for t in taus],
        "adev_rad_s": [float(a) for a in adev],
        "count": [int(c) for c in count],
    }


def fit_profile_t0(config: GyroConfig, stamp_ns: IntArray, estimate: FloatArray) -> int:
    """Start of the bag's periodic profile that best explains the estimate (least squares)."""
    profile = config.profile
    period_ns = profile.period_s * NS_PER_S
    ok = np.isfinite(estimate)
    s, e = stamp_ns[ok], estimate[ok]
    step = max(1, s.size // 20_000)
    s, e = s[::step], e[::step]
    rel = (s - s[0]).astype(np.float64)

    def sse(offsets_ns: FloatArray) -> FloatArray:
        t = (rel[None, :] + offsets_ns[:, None]) / NS_PER_S
        return np.asarray(np.sum((profile(t) - e[None, :]) ** 2, axis=1))

    coarse = np.linspace(0.0, period_ns, 512, endpoint=False)
    best = np.concatenate([sse(chunk) for chunk in np.array_split(coarse, 16)])
    c = coarse[int(np.argmin(best))]
    fine = c + np.linspace(-period_ns / 512, period_ns / 512, 257)
    offset = fine[int(np.argmin(sse(fine)))]
    return int(s[0] - round(offset))


# --- replay -----------------------------------------------------------------------------


def replay_bag(path: str | Path, *, allan: bool = True) -> ReplayResult:
    """Replay a gyro bag offline and score it; see the module docstring.

    Raises:
        BagError: Missing path, not a bag, empty directory, no gyro topics, no cberb_ros
            configuration in the bag, or a corrupt (not merely truncated) file.
    """
    t_start = time.perf_counter()
    with BagReader(path) as reader:
        topics = {name: info.message_count for name, info in reader.topics.items()}
        names = {t: _find_topic(topics, t) for t in GYRO_TOPICS}
        freq_topic = names[MODAL_FREQUENCIES]
        if freq_topic is None:
            missing = [t for t in GYRO_TOPICS if names[t] is None]
            msg = (
                f"{reader.path}: no {MODAL_FREQUENCIES} topic, nothing to invert (missing "
                f"gyro topics {missing}; topics in the bag: {sorted(topics) or 'none'})"
            )
            raise BagError(msg)
        for expected, found in names.items():
            if found is None:
                continue
            got = reader.topics[found].msgtype
            if got != TOPIC_TYPES[expected]:
                msg = f"{reader.path}: topic {found} has type {got}, not {TOPIC_TYPES[expected]}"
                raise BagError(msg)
        if topics[freq_topic] == 0 and not reader.truncated:
            msg = f"{reader.path}: {freq_topic} has no messages"
            raise BagError(msg)
        config = GyroConfig.from_custom_data(reader.read_custom_data(), where=str(reader.path))
        wanted = [v for k, v in names.items() if v is not None and k != DIAGNOSTICS]
        raw = reader.read_messages(wanted)
        truncated = reader.truncated
        truncation = [str(t) for t in reader.truncations]
        recovered = reader.recovered_message_count
    messages_read = sum(len(r) for r in raw.values())

    op = config.operating_point()
    axis = config.axis_index
    estimator = RateEstimator(op, config.noise)

    # Offline inversion: rate_estimator's filter and call, over every pair at once.
    fr = raw[freq_topic]
    freqs = decode_vector3_stamped(fr.payloads)
    lo, hi, z = freqs.xyz[:, 0], freqs.xyz[:, 1], freqs.xyz[:, 2]
    measurable = np.isfinite(lo) & np.isfinite(hi) & np.isin(z, (-1.0, 0.0, 1.0))
    whirl = np.where(measurable, z, 1.0).astype(np.int64)
    safe_lo = np.where(measurable, lo, 1.0)
    safe_hi = np.where(measurable, hi, 1.0)
    rate, ok = estimator.estimate(safe_lo, safe_hi, whirl)
    valid = np.asarray(ok & measurable)
    offline = Series(freqs.stamp_ns, np.where(valid, rate, np.nan), fr.log_time_ns)
    t0_ns = int(freqs.stamp_ns[0]) if freqs.stamp_ns.size else 0

    online: dict[str, Series] = {}
    for topic in ONLINE_TOPICS:
        online_name = names[topic]
        if online_name is None:
            continue
        batch = decode_imu(raw[online_name].payloads)
        online[topic] = Series(
            batch.stamp_ns, batch.angular_velocity_rad_s[:, axis], raw[online_name].log_time_ns
        )
    online_topic = next((t for t in ONLINE_TOPICS if t in online and online[t].stamp_ns.size), None)
    if online_topic is None:
        online_topic = next((t for t in ONLINE_TOPICS if t in online), None)

    # Commanded rate on the frequency stamps.
    command: FloatArray | None = None
    source = "none"
    cmd_name = names[SPIN_RATE_CMD]
    if cmd_name is not None and len(raw[cmd_name]):
        cmds = decode_vector3_stamped(raw[cmd_name].payloads)
        order = np.argsort(cmds.stamp_ns, kind="stable")
        cs, cv = cmds.stamp_ns[order], cmds.xyz[order, axis]
        idx = np.searchsorted(cs, offline.stamp_ns, side="right") - 1
        command = np.where(idx >= 0, cv[np.maximum(idx, 0)], np.nan)
        source = SPIN_RATE_CMD
    elif config.source == "record" or cmd_name is None:
        kind = config.profile.kind
        if kind == "none":
            command = np.zeros(offline.stamp_ns.size)
            source = "profile none (rate 0)"
        elif offline.stamp_ns.size:
            if kind == "constant":
                t0 = t0_ns
                source = "profile constant"
            else:
                t0 = fit_profile_t0(config, offline.stamp_ns, offline.rate_rad_s)
                source = f"profile {kind} (start fitted to the estimate; lag absorbed)"
            command = config.profile((offline.stamp_ns - t0) / NS_PER_S)

    metrics = _metrics(config, offline, valid, online, online_topic, command, allan)
    if command is not None:
        metrics["command_clamped_samples"] = int(
            np.sum(np.abs(command[np.isfinite(command)]) > max_rate_rad_s(op))
        )
    result = ReplayResult(
        path=Path(path),
        config=config,
        topics=topics,
        truncated=truncated,
        truncation=truncation,
        recovered_message_count=recovered,
        t0_ns=t0_ns,
        offline=offline,
        valid=valid,
        online=online,
        online_topic=online_topic,
        command=command,
        command_source=source,
        metrics=metrics,
        messages_read=messages_read,
    )
    result.elapsed_s = time.perf_counter() - t_start
    return result


def _match(a: IntArray, b: IntArray) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Indices of equal stamps in ``a`` and ``b`` (first occurrence of each)."""
    _, ia, ib = np.intersect1d(a, b, assume_unique=False, return_indices=True)
    return ia, ib


def _metrics(
    config: GyroConfig,
    offline: Series,
    valid: npt.NDArray[np.bool_],
    online: dict[str, Series],
    online_topic: str | None,
    command: FloatArray | None,
    allan: bool,
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    # Offline against each recorded online estimate: same code path, so identical.
    agreement: dict[str, Any] = {}
    for topic, series in online.items():
        ia, ib = _match(offline.stamp_ns, series.stamp_ns)
        ia_ok = valid[ia]
        a, b = offline.rate_rad_s[ia[ia_ok]], series.rate_rad_s[ib[ia_ok]]
        diff = np.abs(a - b)
        agreement[topic] = {
            "messages": int(series.stamp_ns.size),
            "matched": int(ia_ok.sum()),
            "unmatched": int(series.stamp_ns.size - ia_ok.sum()),
            "identical": bool(a.size == series.stamp_ns.size and np.array_equal(a, b)),
            "max_abs_diff_rad_s": float(diff.max()) if diff.size else None,
        }
    out["offline_vs_online"] = agreement

    errors: dict[str, Any] = {}
    period_s = _period_s(offline.stamp_ns, config)
    if command is not None:
        errors["offline"] = error_stats(offline.rate_rad_s, command)
        if online_topic is not None:
            s = online[online_topic]
            ia, ib = _match(offline.stamp_ns, s.stamp_ns)
            errors["online"] = error_stats(s.rate_rad_s[ib], command[ia])
        else:
            errors["online"] = None
    else:
        errors = {"offline": None, "online": None}
    out["errors"] = errors

    latency: dict[str, Any] = {"tracking_lag_s": None}
    if command is not None:
        latency["tracking_lag_s"] = tracking_lag_s(command, offline.rate_rad_s, period_s)
    if online_topic is not None:
        s = online[online_topic]
        latency["online_log_minus_stamp"] = _latency_stats(s.log_time_ns - s.stamp_ns)
        ia, ib = _match(offline.stamp_ns, s.stamp_ns)
        latency["online_minus_frequencies_log"] = _latency_stats(
            s.log_time_ns[ib] - offline.log_time_ns[ia]
        )
    else:
        latency["online_log_minus_stamp"] = None
        latency["online_minus_frequencies_log"] = None
    out["latency"] = latency

    out["allan"] = None
    if allan and command is not None:
        out["allan"] = allan_deviation(offline.rate_rad_s - command, 1.0 / period_s)
    return out


def _period_s(stamps: IntArray, config: GyroConfig) -> float:
    if stamps.size > 1:
        d = np.diff(stamps)
        med = float(np.median(d))
        if med > 0:
            return med / NS_PER_S
    return 1.0 / config.publish_rate


# --- plot -------------------------------------------------------------------------------


def plot_replay(result: ReplayResult, out: str | Path) -> Path:
    """PNG of rates, errors, latency against time and the Allan deviation.

    Raises:
        BagError: The file cannot be written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    off = result.offline
    t = (off.stamp_ns - result.t0_ns) / NS_PER_S
    step = max(1, t.size // 20_000)
    fig, axes = plt.subplots(4, 1, figsize=(9, 11), constrained_layout=True)
    ax = axes[0]
    if result.command is not None:
        ax.plot(t[::step], result.command[::step], "k-", lw=1.2, label="commanded")
    ax.plot(t[::step], off.rate_rad_s[::step], lw=0.7, label="offline inversion")
    for topic, s in result.online.items():
        ts = (s.stamp_ns - result.t0_ns) / NS_PER_S
        st = max(1, ts.size // 20_000)
        ax.plot(ts[::st], s.rate_rad_s[::st], lw=0.5, ls="--", label=f"online {topic}")
    ax.set_ylabel("rate (rad/s)")
    ax.set_title(f"{result.path.name}: {result.config.profile.kind} profile")
    ax.legend(loc="upper right", fontsize=8)

    ax = axes[1]
    matched = None
    if result.online_topic is not None:
        s = result.online[result.online_topic]
        ia, ib = _match(off.stamp_ns, s.stamp_ns)
        st = max(1, ia.size // 20_000)
        matched = (s, ia, ib, st)
    if result.command is not None:
        ax.plot(
            t[::step],
            (off.rate_rad_s - result.command)[::step],
            lw=0.6,
            label="offline - commanded",
        )
        if matched is not None:
            s, ia, ib, st = matched
            ax.plot(
                t[ia][::st],
                (s.rate_rad_s[ib] - result.command[ia])[::st],
                lw=0.5,
                ls="--",
                label="online - commanded",
            )
    if matched is not None:
        s, ia, ib, st = matched
        ax.plot(
            t[ia][::st],
            (off.rate_rad_s[ia] - s.rate_rad_s[ib])[::st],
            lw=0.8,
            label="offline - online",
        )
    ax.set_ylabel("error (rad/s)")
    ax.legend(loc="upper right", fontsize=8)

    ax = axes[2]
    if result.online_topic is not None:
        s = result.online[result.online_topic]
        ts = (s.stamp_ns - result.t0_ns) / NS_PER_S
        st = max(1, ts.size // 20_000)
        ax.plot(
            ts[::st],
            (s.log_time_ns - s.stamp_ns)[::st] / 1e6,
            ".",
            ms=1,
            label=f"{result.online_topic}: log time - stamp",
        )
        ax.legend(loc="upper right", fontsize=8)
    lag = result.metrics.get("latency", {}).get("tracking_lag_s")
    if lag is not None:
        ax.axhline(lag * 1e3, color="k", ls=":", label=f"tracking lag {lag * 1e3:.3g} ms")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_ylabel("latency (ms)")
    ax.set_xlabel("time (s)")

    ax = axes[3]
    allan = result.metrics.get("allan")
    if allan:
        ax.loglog(allan["tau_s"], allan["adev_rad_s"], "o-", ms=3)
    ax.set_xlabel("averaging time tau (s)")
    ax.set_ylabel("Allan deviation of rate error (rad/s)")
    ax.grid(True, which="both", alpha=0.3)
    try:
        fig.savefig(out, dpi=100)
    except OSError as exc:
        msg = f"{out}: cannot write the plot: {exc.strerror or exc}"
        raise BagError(msg) from None
    finally:
        plt.close(fig)
    return out


__all__ = [
    "ReplayResult",
    "Series",
    "allan_deviation",
    "error_stats",
    "fit_profile_t0",
    "plot_replay",
    "replay_bag",
    "tracking_lag_s",
]

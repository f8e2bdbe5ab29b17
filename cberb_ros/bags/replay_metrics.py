"""Scores of a replay: errors against the command, tracking lag, latencies, Allan deviation.

The array functions (:func:`error_stats`, :func:`tracking_lag_s`, :func:`allan_deviation`,
:func:`latency_stats`) work on plain rate signals; :func:`replay_metrics` applies them to a
replay's offline and online estimates and returns the metric sections of the
``cberb replay --json`` object (layout in docs/bags.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.config import GyroConfig
from cberb_ros.interfaces import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
# The tracking lag is searched up to this long (and a quarter of the record).
MAX_LAG_S = 1.0


@dataclass(frozen=True)
class Series:
    """A rate signal on header stamps."""

    stamp_ns: IntArray
    rate_rad_s: FloatArray
    log_time_ns: IntArray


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


def latency_stats(delay_ns: IntArray) -> dict[str, Any] | None:
    """Count, mean, median, 99th percentile and maximum of delays (s); None without any."""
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


def match_stamps(a: IntArray, b: IntArray) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Indices of equal stamps in ``a`` and ``b`` (first occurrence of each)."""
    _, ia, ib = np.intersect1d(a, b, assume_unique=False, return_indices=True)
    return ia, ib


def replay_metrics(
    config: GyroConfig,
    offline: Series,
    valid: npt.NDArray[np.bool_],
    online: dict[str, Series],
    online_topic: str | None,
    command: FloatArray | None,
    allan: bool,
) -> dict[str, Any]:
    """The ``offline_vs_online``, ``errors``, ``latency`` and ``allan`` sections of a replay.

    Args:
        config: The bag's configuration (publish rate when the stamps give no period).
        offline: The offline inversion on the frequency stamps (NaN where invalid).
        valid: Samples the inversion accepted.
        online: Recorded online estimates, by topic.
        online_topic: The online estimate scored against the command, if any.
        command: Commanded rate on the offline stamps, or None.
        allan: Whether to compute the Allan deviation.
    """
    out: dict[str, Any] = {}
    # Offline against each recorded online estimate: same code path, so identical.
    agreement: dict[str, Any] = {}
    for topic, series in online.items():
        ia, ib = match_stamps(offline.stamp_ns, series.stamp_ns)
        ia_ok = valid[ia]
        a, b = offline.rate_rad_s[ia[ia_ok]], series.rate_rad_s[ib[ia_ok]]
        diff = np.abs(a - b)
        # Estimates stamped before the first recorded pair: their input is not in the bag.
        before = (
            int(np.count_nonzero(series.stamp_ns < offline.stamp_ns[0]))
            if offline.stamp_ns.size
            else int(series.stamp_ns.size)
        )
        agreement[topic] = {
            "messages": int(series.stamp_ns.size),
            "matched": int(ia_ok.sum()),
            "unmatched": int(series.stamp_ns.size - ia_ok.sum()),
            "before_record": before,
            # Nothing compared is no agreement: identical only where messages were matched.
            "identical": bool(
                a.size > 0 and a.size == series.stamp_ns.size - before and np.array_equal(a, b)
            ),
            "max_abs_diff_rad_s": float(diff.max()) if diff.size else None,
        }
    out["offline_vs_online"] = agreement

    errors: dict[str, Any] = {}
    period_s = sample_period_s(offline.stamp_ns, config)
    if command is not None:
        errors["offline"] = error_stats(offline.rate_rad_s, command)
        if online_topic is not None:
            s = online[online_topic]
            ia, ib = match_stamps(offline.stamp_ns, s.stamp_ns)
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
        latency["online_log_minus_stamp"] = latency_stats(s.log_time_ns - s.stamp_ns)
        ia, ib = match_stamps(offline.stamp_ns, s.stamp_ns)
        latency["online_minus_frequencies_log"] = latency_stats(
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


def sample_period_s(stamps: IntArray, config: GyroConfig) -> float:
    """Median spacing of the stamps (s), or the configured period when they give none."""
    if stamps.size > 1:
        d = np.diff(stamps)
        med = float(np.median(d))
        if med > 0:
            return med / NS_PER_S
    return 1.0 / config.publish_rate


__all__ = [
    "MAX_LAG_S",
    "Series",
    "allan_deviation",
    "error_stats",
    "latency_stats",
    "match_stamps",
    "replay_metrics",
    "sample_period_s",
    "tracking_lag_s",
]


# --- streamed accumulators ------------------------------------------------------------------
# Each takes a bag block by block and ends with what its array function above returns for
# the whole record (up to the order of floating-point sums); the tests hold them together.


def _dot(a: FloatArray, b: FloatArray) -> float:
    """Inner product without BLAS: a threaded BLAS costs milliseconds a call on a busy host."""
    return float(np.einsum("i,i->", a, b))


class ErrorAccumulator:
    """:func:`error_stats` over blocks (Chan et al.'s pairwise update of means and co-moments)."""

    def __init__(self) -> None:
        self.n = 0
        self._sum_e2 = 0.0
        self._max_abs = 0.0
        self._max_ref = 0.0
        self._mean_e = self._m2_e = 0.0
        self._mean_r = self._mean_x = self._m2_r = self._c_rx = 0.0

    def add(self, estimate: FloatArray, reference: FloatArray) -> None:
        """One block of estimates and the references they are scored against."""
        ok = np.isfinite(estimate) & np.isfinite(reference)
        x, r = estimate[ok], reference[ok]
        nb = int(x.size)
        if nb == 0:
            return
        e = x - r
        mean_e, mean_r, mean_x = float(e.mean()), float(r.mean()), float(x.mean())
        ec, rc, xc = e - mean_e, r - mean_r, x - mean_x
        m2_e, m2_r, c_rx = _dot(ec, ec), _dot(rc, rc), _dot(rc, xc)
        na, n = self.n, self.n + nb
        de, dr, dx = mean_e - self._mean_e, mean_r - self._mean_r, mean_x - self._mean_x
        f = na * nb / n
        self._m2_e += m2_e + de * de * f
        self._m2_r += m2_r + dr * dr * f
        self._c_rx += c_rx + dr * dx * f
        self._mean_e += de * nb / n
        self._mean_r += dr * nb / n
        self._mean_x += dx * nb / n
        self.n = n
        self._sum_e2 += _dot(e, e)
        self._max_abs = max(self._max_abs, float(np.abs(e).max()))
        self._max_ref = max(self._max_ref, float(np.abs(r).max()))

    def result(self) -> dict[str, Any]:
        """The :func:`error_stats` dict."""
        n = self.n
        if n == 0:
            return error_stats(np.zeros(0), np.zeros(0))
        var = self._m2_r
        scale: float | None
        if var > 1e-12 * n * max(1.0, self._max_ref**2):
            scale = self._c_rx / var - 1.0
        elif abs(self._mean_r) > 0:
            scale = self._mean_x / self._mean_r - 1.0
        else:
            scale = None
        return {
            "n": n,
            "rms_rad_s": math.sqrt(self._sum_e2 / n),
            "bias_rad_s": self._mean_e,
            "std_rad_s": math.sqrt(max(self._m2_e, 0.0) / n),
            "max_abs_error_rad_s": self._max_abs,
            "scale_factor_error": scale,
        }


class LagAccumulator:
    """:func:`tracking_lag_s` over blocks: the cross-correlation summed block by block.

    Args:
        max_lag: Shifts kept, in samples (at least what the final record asks for; a longer
            record than this bound allows is searched up to the bound).
    """

    def __init__(self, max_lag: int) -> None:
        self.k = max(2, int(max_lag))
        self.n = 0
        self._xc = np.zeros(self.k + 1)
        self._tail_c = np.zeros(0)  # the last k commands (compressed to finite pairs)
        self._head_e2 = np.zeros(0)  # e^2 of the first k + 1 estimates
        self._e2 = 0.0
        self._c2 = 0.0
        self._c_min = math.inf
        self._c_max = -math.inf
        self._c_absmax = 0.0

    def add(self, command: FloatArray, estimate: FloatArray) -> None:
        """One block of commanded and estimated rates on the same stamps."""
        ok = np.isfinite(command) & np.isfinite(estimate)
        c, e = command[ok], estimate[ok]
        b = int(c.size)
        if b == 0:
            return
        ext = np.concatenate([self._tail_c, c])
        lead = self._tail_c.size
        # Padding past every shift kept: negative lags wrap into zeros, not into data.
        size = 1 << math.ceil(math.log2(ext.size + max(b, self.k + 1)))
        # corr[lag] = sum_j e[j] ext[j + lag]; shift k pairs e[j] with ext[lead + j - k].
        corr = np.fft.irfft(np.fft.rfft(ext, size) * np.conj(np.fft.rfft(e, size)), size)
        ks = np.arange(self.k + 1)
        self._xc += corr[(lead - ks) % size]
        if self._head_e2.size <= self.k:
            self._head_e2 = np.concatenate(
                [self._head_e2, (e * e)[: self.k + 1 - self._head_e2.size]]
            )
        self._tail_c = ext[-self.k :]
        self.n += b
        self._e2 += _dot(e, e)
        self._c2 += _dot(c, c)
        self._c_min = min(self._c_min, float(c.min()))
        self._c_max = max(self._c_max, float(c.max()))
        self._c_absmax = max(self._c_absmax, float(np.abs(c).max()))

    def result(self, period_s: float) -> float | None:
        """The lag (s), as :func:`tracking_lag_s` finds it on the whole record."""
        n = self.n
        if n < 16 or self._c_max - self._c_min <= 1e-12 * max(1.0, self._c_absmax):
            return None
        max_lag = min(self.k, max(2, int(min(MAX_LAG_S / period_s, n // 4))))
        k = np.arange(max_lag + 1)
        e2_prefix = np.concatenate([[0.0], np.cumsum(self._head_e2)])[k]
        c2_suffix = np.concatenate([[0.0], np.cumsum((self._tail_c * self._tail_c)[::-1])])[k]
        mse = ((self._e2 - e2_prefix) + (self._c2 - c2_suffix) - 2.0 * self._xc[k]) / (n - k)
        best = int(np.argmin(mse))
        frac = 0.0
        if 0 < best < max_lag:
            y0, y1, y2 = mse[best - 1], mse[best], mse[best + 1]
            den = y0 - 2 * y1 + y2
            frac = float(0.5 * (y0 - y2) / den) if den > 0 else 0.0
        return (best + frac) * period_s


class DelayAccumulator:
    """:func:`latency_stats` over blocks; the delays are kept (int32 while they fit)."""

    def __init__(self, capacity: int = 1 << 16) -> None:
        self._data = np.empty(max(16, capacity), np.int32)
        self._n = 0

    def add(self, delay_ns: IntArray) -> None:
        """One block of delays (ns)."""
        d = np.asarray(delay_ns)
        if d.size == 0:
            return
        if self._data.dtype == np.int32 and (
            int(d.min()) < np.iinfo(np.int32).min or int(d.max()) > np.iinfo(np.int32).max
        ):
            self._data = self._data.astype(np.int64)
        need = self._n + d.size
        if need > self._data.size:
            grown = np.empty(max(need, int(self._data.size * 1.5)), self._data.dtype)
            grown[: self._n] = self._data[: self._n]
            self._data = grown
        self._data[self._n : need] = d
        self._n = need

    def result(self) -> dict[str, Any] | None:
        """The :func:`latency_stats` dict."""
        return latency_stats(self._data[: self._n].astype(np.int64))


class PeriodAccumulator:
    """The median spacing of a stream of stamps, from counts of each spacing.

    Counts stay few on a sample grid; past ``max_distinct`` distinct spacings (jittery
    stamps) they are kept to the microsecond.
    """

    def __init__(self, max_distinct: int = 100_000) -> None:
        self._counts: dict[int, int] = {}
        self._last: int | None = None
        self._quantum = 1
        self._max = max_distinct

    def add(self, stamps: IntArray) -> None:
        """One block of stamps, in the order recorded."""
        if stamps.size == 0:
            return
        s = stamps if self._last is None else np.concatenate([[self._last], stamps])
        self._last = int(stamps[-1])
        d = np.diff(s)
        if d.size == 0:
            return
        if self._quantum > 1:
            d = np.round(d / self._quantum).astype(np.int64) * self._quantum
        values, counts = np.unique(d, return_counts=True)
        for v, c in zip(values.tolist(), counts.tolist(), strict=True):
            self._counts[v] = self._counts.get(v, 0) + c
        if len(self._counts) > self._max and self._quantum == 1:
            self._quantum = 1000
            merged: dict[int, int] = {}
            for v, c in self._counts.items():
                key = round(v / 1000) * 1000
                merged[key] = merged.get(key, 0) + c
            self._counts = merged

    def median_ns(self) -> float | None:
        """The median spacing (ns), as ``np.median`` of the spacings gives it."""
        total = sum(self._counts.values())
        if total == 0:
            return None
        keys = sorted(self._counts)
        cum = np.cumsum([self._counts[k] for k in keys])
        lo = keys[int(np.searchsorted(cum, (total - 1) // 2, side="right"))]
        hi = keys[int(np.searchsorted(cum, total // 2, side="right"))]
        return (lo + hi) / 2.0


__all__ += [
    "DelayAccumulator",
    "ErrorAccumulator",
    "LagAccumulator",
    "PeriodAccumulator",
]

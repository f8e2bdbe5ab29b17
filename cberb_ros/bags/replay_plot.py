"""PNG of a replay: rates, errors and latency against time, and the Allan deviation.

A streamed replay keeps for the plot only what a PNG can show: :class:`PlotData` collects
every k-th sample of each curve (k chosen from the bag's message counts so that about
``MAX_POINTS`` remain), block by block.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.errors import BagError
from cberb_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from cberb_ros.bags.replay import ReplayResult

MAX_POINTS = 20_000
"""Curves are thinned to about this many points (the PNG cannot show more)."""


class _Thinned:
    """Every ``stride``-th row of a stream of equal-length columns."""

    def __init__(self, expected: int, names: tuple[str, ...]) -> None:
        self.stride = max(1, int(expected) // MAX_POINTS)
        self.index = 0
        self.parts: dict[str, list[npt.NDArray[Any]]] = {n: [] for n in names}

    def add(self, **columns: npt.NDArray[Any]) -> None:
        n = int(next(iter(columns.values())).size)
        if n == 0:
            return
        take = (np.arange(self.index, self.index + n) % self.stride) == 0
        self.index += n
        for name, values in columns.items():
            self.parts[name].append(values[take])

    def get(self, name: str) -> npt.NDArray[Any]:
        parts = self.parts[name]
        return np.concatenate(parts) if parts else np.zeros(0)


@dataclass
class PlotData:
    """The thinned curves of a replay (see the module docstring)."""

    expected_samples: int
    expected_online: int
    offline: _Thinned = field(init=False)
    online: dict[str, _Thinned] = field(init=False, default_factory=dict)
    matched: _Thinned = field(init=False)
    latency: _Thinned = field(init=False)
    has_command: bool = field(init=False, default=False)
    has_matched_error: bool = field(init=False, default=False)
    metrics: dict[str, Any] = field(init=False, default_factory=dict)
    t0_ns: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        """Thinning strides from the expected counts."""
        self.offline = _Thinned(self.expected_samples, ("stamp", "rate", "command"))
        self.matched = _Thinned(self.expected_online, ("stamp", "online_error", "agreement"))
        self.latency = _Thinned(self.expected_online, ("stamp", "delay"))

    def add_offline(
        self, stamps: npt.NDArray[Any], rate: npt.NDArray[Any], command: npt.NDArray[Any] | None
    ) -> None:
        """A block of the offline estimate and the command on the same stamps."""
        self.has_command = self.has_command or command is not None
        cmd = command if command is not None else np.full(stamps.size, np.nan)
        self.offline.add(stamp=stamps, rate=rate, command=cmd)

    def add_online(self, topic: str, stamps: npt.NDArray[Any], rate: npt.NDArray[Any]) -> None:
        """A block of one online estimate."""
        if topic not in self.online:
            self.online[topic] = _Thinned(self.expected_online, ("stamp", "rate"))
        self.online[topic].add(stamp=stamps, rate=rate)

    def add_matched(
        self,
        stamps: npt.NDArray[Any],
        online_error: npt.NDArray[Any] | None,
        agreement: npt.NDArray[Any],
        o_stamps: npt.NDArray[Any],
        delay_ns: npt.NDArray[Any],
    ) -> None:
        """A block of the compared online topic: errors on matched stamps, its latency."""
        self.has_matched_error = self.has_matched_error or online_error is not None
        err = online_error if online_error is not None else np.full(stamps.size, np.nan)
        self.matched.add(stamp=stamps, online_error=err, agreement=agreement)
        self.latency.add(stamp=o_stamps, delay=delay_ns)

    def finish(self, metrics: dict[str, Any], t0_ns: int) -> None:
        """The metrics the plot annotates, and the time origin."""
        self.metrics = metrics
        self.t0_ns = t0_ns


def plot_replay(result: ReplayResult, out: str | Path) -> Path:
    """PNG of rates, errors, latency against time and the Allan deviation.

    Raises:
        BagError: The file cannot be written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    data = result.plot
    t0 = result.t0_ns

    def seconds(stamps: npt.NDArray[Any]) -> npt.NDArray[Any]:
        return (stamps.astype(np.int64) - t0) / NS_PER_S

    fig, axes = plt.subplots(4, 1, figsize=(9, 11), constrained_layout=True)
    ax = axes[0]
    t = seconds(data.offline.get("stamp"))
    if data.has_command:
        ax.plot(t, data.offline.get("command"), "k-", lw=1.2, label="commanded")
    ax.plot(t, data.offline.get("rate"), lw=0.7, label="offline inversion")
    for topic, series in data.online.items():
        ax.plot(
            seconds(series.get("stamp")),
            series.get("rate"),
            lw=0.5,
            ls="--",
            label=f"online {topic}",
        )
    ax.set_ylabel("rate (rad/s)")
    ax.set_title(f"{result.path.name}: {result.config.profile.kind} profile")
    ax.legend(loc="upper right", fontsize=8)

    ax = axes[1]
    if data.has_command:
        err = data.offline.get("rate") - data.offline.get("command")
        ax.plot(t, err, lw=0.6, label="offline - commanded")
    if result.online_topic is not None:
        tm = seconds(data.matched.get("stamp"))
        if data.has_matched_error:
            ax.plot(
                tm, data.matched.get("online_error"), lw=0.5, ls="--", label="online - commanded"
            )
        ax.plot(tm, data.matched.get("agreement"), lw=0.8, label="offline - online")
    ax.set_ylabel("error (rad/s)")
    ax.legend(loc="upper right", fontsize=8)

    ax = axes[2]
    if result.online_topic is not None:
        ax.plot(
            seconds(data.latency.get("stamp")),
            data.latency.get("delay") / 1e6,
            ".",
            ms=1,
            label=f"{result.online_topic}: log time - stamp",
        )
        ax.legend(loc="upper right", fontsize=8)
    lag = data.metrics.get("latency", {}).get("tracking_lag_s")
    if lag is not None:
        ax.axhline(lag * 1e3, color="k", ls=":", label=f"tracking lag {lag * 1e3:.3g} ms")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_ylabel("latency (ms)")
    ax.set_xlabel("time (s)")

    ax = axes[3]
    allan = data.metrics.get("allan")
    if allan:
        ax.loglog(allan["tau_s"], allan["adev_rad_s"], "o-", ms=3)
    ax.set_xlabel("averaging time tau (s)")
    ax.set_ylabel("Allan deviation of rate error (rad/s)")
    ax.grid(True, which="both", alpha=0.3)
    return save_figure(fig, out)


def save_figure(fig: Any, out: Path) -> Path:
    """Write ``fig`` as PNG and close it.

    Raises:
        BagError: The file cannot be written.
    """
    import matplotlib.pyplot as plt

    try:
        fig.savefig(out, dpi=100)
    except OSError as exc:
        msg = f"{out}: cannot write the plot: {exc.strerror or exc}"
        raise BagError(msg) from None
    finally:
        plt.close(fig)
    return out


__all__ = ["MAX_POINTS", "PlotData", "plot_replay", "save_figure"]

"""PNG of a replay: rates, errors and latency against time, and the Allan deviation."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from cberb_ros.bags.errors import BagError
from cberb_ros.bags.replay_metrics import FloatArray, match_stamps
from cberb_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from cberb_ros.bags.replay import ReplayResult

# Curves are thinned to at most about this many points (the PNG cannot show more).
_MAX_POINTS = 20_000


def _every(n: int) -> int:
    """Step that thins ``n`` points to about ``_MAX_POINTS``."""
    return max(1, n // _MAX_POINTS)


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
    step = _every(t.size)
    fig, axes = plt.subplots(4, 1, figsize=(9, 11), constrained_layout=True)
    ax = axes[0]
    if result.command is not None:
        ax.plot(t[::step], result.command[::step], "k-", lw=1.2, label="commanded")
    ax.plot(t[::step], off.rate_rad_s[::step], lw=0.7, label="offline inversion")
    for topic, s in result.online.items():
        ts = (s.stamp_ns - result.t0_ns) / NS_PER_S
        st = _every(ts.size)
        ax.plot(ts[::st], s.rate_rad_s[::st], lw=0.5, ls="--", label=f"online {topic}")
    ax.set_ylabel("rate (rad/s)")
    ax.set_title(f"{result.path.name}: {result.config.profile.kind} profile")
    ax.legend(loc="upper right", fontsize=8)

    ax = axes[1]
    # (time, error, thinning step, style), in the order drawn.
    errors: list[tuple[FloatArray, FloatArray, int, dict[str, Any]]] = []
    if result.command is not None:
        errors.append(
            (t, off.rate_rad_s - result.command, step, {"lw": 0.6, "label": "offline - commanded"})
        )
    if result.online_topic is not None:
        s = result.online[result.online_topic]
        ia, ib = match_stamps(off.stamp_ns, s.stamp_ns)
        st = _every(ia.size)
        if result.command is not None:
            online_error = s.rate_rad_s[ib] - result.command[ia]
            errors.append(
                (t[ia], online_error, st, {"lw": 0.5, "ls": "--", "label": "online - commanded"})
            )
        agreement = off.rate_rad_s[ia] - s.rate_rad_s[ib]
        errors.append((t[ia], agreement, st, {"lw": 0.8, "label": "offline - online"}))
    for x, y, st, style in errors:
        ax.plot(x[::st], y[::st], **style)
    ax.set_ylabel("error (rad/s)")
    ax.legend(loc="upper right", fontsize=8)

    ax = axes[2]
    if result.online_topic is not None:
        s = result.online[result.online_topic]
        ts = (s.stamp_ns - result.t0_ns) / NS_PER_S
        st = _every(ts.size)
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


__all__ = ["plot_replay"]

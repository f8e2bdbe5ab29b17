"""The commanded rate a replay scores against, on the stamps of the frequencies.

A bag with ``/spin_rate_applied`` (gyro_sim's applied rate, on every sample's stamp: the
truth, clamped to the stable range) gives it directly, and so does ``/spin_rate_cmd`` where
the applied rate is missing: each value holds until the next (by header stamp). A live
recording of a profile-driven gyro_sim without the applied rate has neither, so the bag's own
profile stands in; the recording starts somewhere in the node's stream, so the profile's
start is fitted to the offline estimate by least squares (which absorbs the tracker lag).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.cdr import decode_vector3_stamped
from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.reader import RawMessages
from cberb_ros.interfaces import NS_PER_S, SPIN_RATE_APPLIED, SPIN_RATE_CMD

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def commanded_rate(
    config: GyroConfig,
    stamp_ns: IntArray,
    estimate: FloatArray,
    commands: RawMessages | None,
    *,
    profile_known: bool = True,
) -> tuple[FloatArray | None, str]:
    """The commanded rate on ``stamp_ns`` and where it comes from (``command_source``).

    Args:
        config: The bag's configuration (profile, sensitive axis, source).
        stamp_ns: Stamps of the frequency pairs.
        estimate: Offline estimate on those stamps (NaN where invalid), for the profile fit.
        commands: The bag's ``/spin_rate_cmd`` messages, or None when it has no such topic.
        profile_known: Whether the configuration's profile is the one the bag was made with
            (not so when the operating point came from diagnostics or flags alone).

    Returns:
        The command (None when there is none to compare with) and its source: ``/spin_rate_cmd``,
        ``profile ...`` or ``none``.
    """
    if commands is not None and len(commands):
        return held_commands(commands, stamp_ns, config.axis_index), SPIN_RATE_CMD
    if not profile_known:
        return None, "none"
    if config.source == "record" or commands is None:
        kind = config.profile.kind
        if kind == "none":
            return np.zeros(stamp_ns.size), "profile none (rate 0)"
        if stamp_ns.size:
            if kind == "constant":
                t0 = int(stamp_ns[0])
                source = "profile constant"
            else:
                t0 = fit_profile_t0(config, stamp_ns, estimate)
                source = f"profile {kind} (start fitted to the estimate; lag absorbed)"
            return config.profile((stamp_ns - t0) / NS_PER_S), source
    return None, "none"


def held_commands(commands: RawMessages, stamp_ns: IntArray, axis: int) -> FloatArray:
    """Each command held until the next one (by header stamp); NaN before the first."""
    cmds = decode_vector3_stamped(commands.payloads)
    order = np.argsort(cmds.stamp_ns, kind="stable")
    cs, cv = cmds.stamp_ns[order], cmds.xyz[order, axis]
    idx = np.searchsorted(cs, stamp_ns, side="right") - 1
    return np.where(idx >= 0, cv[np.maximum(idx, 0)], np.nan)


class CommandStream:
    """The commanded rate block by block, as :func:`commanded_rate` gives it for a whole bag.

    Args:
        config: The bag's configuration.
        mode: ``topic`` (``/spin_rate_cmd`` held), ``zeros`` (profile none), ``profile``
            (the bag's profile from ``t0_ns``; None: from the first stamp) or ``none``.
        source: The ``command_source`` text.
        t0_ns: Start of the profile.
    """

    def __init__(self, config: GyroConfig, mode: str, source: str, t0_ns: int | None = None):
        self.config = config
        self.mode = mode
        self.source = source
        self.t0_ns = t0_ns
        self._last: tuple[int, float] | None = None  # the last command of earlier blocks

    def at(
        self, stamp_ns: IntArray, cmd_stamp_ns: IntArray, cmd_value: FloatArray
    ) -> FloatArray | None:
        """The command on ``stamp_ns``, given this block's commands (stamp, value)."""
        if self.mode == "none":
            return None
        if self.mode == "zeros":
            return np.zeros(stamp_ns.size)
        if self.mode == "profile":
            if self.t0_ns is None and stamp_ns.size:
                self.t0_ns = int(stamp_ns[0])
            t0 = self.t0_ns or 0
            return self.config.profile((stamp_ns - t0) / NS_PER_S)
        order = np.argsort(cmd_stamp_ns, kind="stable")
        cs, cv = cmd_stamp_ns[order], cmd_value[order]
        if self._last is not None:
            cs = np.concatenate([[self._last[0]], cs])
            cv = np.concatenate([[self._last[1]], cv])
        idx = np.searchsorted(cs, stamp_ns, side="right") - 1
        out = (
            np.where(idx >= 0, cv[np.maximum(idx, 0)], np.nan)
            if cs.size
            else np.full(stamp_ns.size, np.nan)
        )
        if cs.size:
            self._last = (int(cs[-1]), float(cv[-1]))
        return np.asarray(out, dtype=np.float64)


def plan_command(
    config: GyroConfig, commands: int | None, *, profile_known: bool, applied: bool = False
) -> tuple[str, str]:
    """How :class:`CommandStream` gets the command: ``(mode, command_source)``.

    Args:
        config: The bag's configuration.
        commands: Messages on the truth topic (``GyroTopics.truth``); None when the bag
            has no such topic.
        profile_known: As for :func:`commanded_rate`.
        applied: The truth topic is the applied rate (``/spin_rate_applied``), not the
            command.

    The mode ``fit`` means: the profile, its start fitted to the estimate first.
    """
    if commands:
        return "topic", SPIN_RATE_APPLIED if applied else SPIN_RATE_CMD
    if not profile_known:
        return "none", "none"
    if config.source == "record" or commands is None:
        kind = config.profile.kind
        if kind == "none":
            return "zeros", "profile none (rate 0)"
        if kind == "constant":
            return "profile", "profile constant"
        return "fit", f"profile {kind} (start fitted to the estimate; lag absorbed)"
    return "none", "none"


def fit_profile_t0(config: GyroConfig, stamp_ns: IntArray, estimate: FloatArray) -> int:
    """Start of the bag's periodic profile that best explains the estimate (least squares)."""
    profile = config.profile
    profile_period_ns = profile.period_s * NS_PER_S
    ok = np.isfinite(estimate)
    s, e = stamp_ns[ok], estimate[ok]
    step = max(1, s.size // 20_000)
    s, e = s[::step], e[::step]
    rel = (s - s[0]).astype(np.float64)

    def sse(offsets_ns: FloatArray) -> FloatArray:
        t = (rel[None, :] + offsets_ns[:, None]) / NS_PER_S
        return np.asarray(np.sum((profile(t) - e[None, :]) ** 2, axis=1))

    coarse = np.linspace(0.0, profile_period_ns, 512, endpoint=False)
    best = np.concatenate([sse(chunk) for chunk in np.array_split(coarse, 16)])
    c = coarse[int(np.argmin(best))]
    fine = c + np.linspace(-profile_period_ns / 512, profile_period_ns / 512, 257)
    offset = fine[int(np.argmin(sse(fine)))]
    return int(s[0] - round(offset))


__all__ = ["CommandStream", "commanded_rate", "fit_profile_t0", "held_commands", "plan_command"]

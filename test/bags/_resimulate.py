"""Re-running gyro_sim's model from a bag's own configuration, to check recordings against it.

``resimulate`` re-runs a simulated bag from its seed in one call; ``resimulate_recording``
re-runs a live, profile-driven gyro_sim from its first sample and locates a recording
(which starts mid-stream) in that stream. Tests import this module as ``_resimulate``
(test/bags/conftest.py puts this directory on ``sys.path``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.config import GyroConfig
from cberb_ros.bags.errors import BagError
from cberb_ros.bags.simulate import make_simulator
from cberb_ros.interfaces import NS_PER_S, period_ns
from cberb_ros.sensor.measurement import Measurement


def resimulate(config: GyroConfig, rates_rad_s: npt.ArrayLike) -> Measurement:
    """Re-run the model from the start with the bag's own seed (one call, no blocks)."""
    return make_simulator(config).simulate(rates_rad_s)


def resimulate_recording(
    config: GyroConfig,
    stamp_ns: npt.ArrayLike,
    lower_hz: npt.ArrayLike,
    *,
    max_samples: int = 2_000_000,
    block: int = 16_384,
    rtol: float = 0.0,
) -> tuple[npt.NDArray[np.int64], Measurement]:
    """Re-run a live, profile-driven gyro_sim from its first sample to find a recording in it.

    A recording starts somewhere in the node's stream. With the node's seed and profile the
    stream is known: sample k has rate ``profile.at(k * period / 1e9)`` (the node's own
    call). The first recorded lower frequency locates the recording (the closest sample
    within ``rtol`` relative; 0: exact float equality, which holds in the environment that
    recorded it); the stamps, on the node's sample grid, give every other sample's index.

    Returns:
        The stream index of each recorded sample, and the re-simulated stream up to the last.

    Raises:
        BagError: Stamps off the sample grid (the node resynchronised its clock), or the
            first recorded pair is not in the first ``max_samples`` samples.
    """
    stamps = np.asarray(stamp_ns, dtype=np.int64)
    lower = np.asarray(lower_hz, dtype=np.float64)
    if stamps.size == 0:
        msg = "no samples to locate"
        raise BagError(msg)
    period = period_ns(config.publish_rate)
    rel = stamps - stamps[0]
    if np.any(rel % period):
        msg = f"stamps are not on one {period} ns sample grid (the node's clock resynchronised)"
        raise BagError(msg)
    offsets = rel // period
    span = int(offsets.max()) + 1
    sim = make_simulator(config)
    profile = config.profile
    parts: list[Measurement] = []
    k0: int | None = None
    done = 0
    while done < max_samples and (k0 is None or done < k0 + span):
        rates = [profile.at((k * period) / NS_PER_S) for k in range(done, done + block)]
        m = sim.simulate(rates)
        parts.append(m)
        if k0 is None:
            miss = np.abs(m.lower_hz - lower[0])
            best = int(np.argmin(miss))
            if miss[best] <= rtol * abs(lower[0]):
                k0 = done + best
        done += block
    if k0 is None or done < k0 + span:
        msg = f"the first recorded pair is not in the first {max_samples} re-simulated samples"
        raise BagError(msg)
    whole = Measurement(
        **{
            f: np.concatenate([getattr(p, f) for p in parts])
            for f in (
                "rate_rad_s",
                "lower_hz",
                "upper_hz",
                "whirl",
                "rate_estimate_rad_s",
                "valid",
                "rate_variance",
                "clamped",
            )
        }
    )
    return k0 + offsets, whole

"""Random error sources of the sensor: tracker readout, Brownian motion, bias references."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.errors import ParameterError
from ..model.parameters import check_finite

__all__ = ["NoiseSettings", "IDEAL"]


@dataclass(frozen=True)
class NoiseSettings:
    """Two frequency trackers (one per mode) with white noise, a common drift and a bandwidth.

    Each tracker (for example a PLL locked to one mode) reports its mode's frequency through a
    first-order low-pass of bandwidth ``tracker_bandwidth_hz``: the reported frequency follows
    the true one with time constant 1 / (2 pi B), and the tracker's white frequency noise of
    one-sided density ``white_noise_hz_per_sqrt_hz`` keeps that density at low frequency
    whatever the sample rate (so the angle random walk does not depend on it); its
    per-sample standard deviation is n sqrt(pi B / 2) for a sample rate well above B. The
    two trackers' white noise is independent. The drift is a random walk of density
    ``drift_hz_per_sqrt_s`` common to both modes, so it moves the frequencies but nearly
    cancels in the split and hence in the rate.

    The physical sources (see ``cberb_ros.sensor.errors``): each mode runs as a
    self-sustained oscillator whose Brownian motion adds the white frequency noise
    S_f = f0 k_B T / (2 pi Q E_c) to its tracker's (carrier energy E_c at the amplitude of
    the end body's centre of mass), and each bias voltage comes from a reference with white
    noise, a 1/f (flicker) part and a random walk; the modes move with the actual voltages
    while the estimator inverts with the nominal ones.

    Args:
        enabled: False gives the ideal sensor: exact frequencies, no lag, no noise, no drift.
        white_noise_hz_per_sqrt_hz: white frequency noise density of each tracker's readout
            electronics, Hz/sqrt(Hz) (one-sided).
        drift_hz_per_sqrt_s: common-mode frequency random-walk density, Hz/sqrt(s).
        tracker_bandwidth_hz: -3 dB bandwidth of each tracker, Hz.
        thermomechanical_noise: the modes' Brownian frequency noise on.
        amplitude_drive_m, amplitude_sense_m: carrier amplitude of each mode at the body's
            centre of mass, m.
        bias_noise_v_per_sqrt_hz: white noise density of each bias reference, V/sqrt(Hz).
        bias_flicker_v: flat floor of each reference's Allan deviation (1/f noise), V.
        bias_drift_v_per_sqrt_s: random-walk density of each reference, V/sqrt(s).
        bias_reference_shared: drive and sense biases share one reference (one noise
            realisation in volts on both); False: two independent references.
    """

    enabled: bool = True
    white_noise_hz_per_sqrt_hz: float = 1e-4
    drift_hz_per_sqrt_s: float = 1e-4
    tracker_bandwidth_hz: float = 50.0
    thermomechanical_noise: bool = True
    amplitude_drive_m: float = 0.2e-6
    amplitude_sense_m: float = 0.2e-6
    bias_noise_v_per_sqrt_hz: float = 50e-9
    bias_flicker_v: float = 0.2e-6
    bias_drift_v_per_sqrt_s: float = 50e-9
    bias_reference_shared: bool = False

    def __post_init__(self) -> None:
        for name in ("enabled", "thermomechanical_noise", "bias_reference_shared"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(
                    f"{name}={getattr(self, name)!r} is not a bool; allowed: True or False"
                )
        for name, unit in (
            ("white_noise_hz_per_sqrt_hz", "Hz/sqrt(Hz)"),
            ("drift_hz_per_sqrt_s", "Hz/sqrt(s)"),
            ("bias_noise_v_per_sqrt_hz", "V/sqrt(Hz)"),
            ("bias_flicker_v", "V"),
            ("bias_drift_v_per_sqrt_s", "V/sqrt(s)"),
        ):
            value = check_finite(name, getattr(self, name), unit=unit, non_negative=True)
            object.__setattr__(self, name, value)
        for name in ("amplitude_drive_m", "amplitude_sense_m"):
            value = check_finite(name, getattr(self, name), unit="m", positive=True)
            object.__setattr__(self, name, value)
        bw = check_finite(
            "tracker_bandwidth_hz", self.tracker_bandwidth_hz, unit="Hz", positive=True
        )
        object.__setattr__(self, "tracker_bandwidth_hz", bw)

    @property
    def frequency_std_hz(self) -> float:
        """Stationary standard deviation of one tracker's white noise, Hz (0 if disabled)."""
        if not self.enabled:
            return 0.0
        return self.white_noise_hz_per_sqrt_hz * math.sqrt(
            0.5 * math.pi * self.tracker_bandwidth_hz
        )

    @property
    def split_std_hz(self) -> float:
        """Standard deviation of the measured split (two independent trackers), Hz."""
        return math.sqrt(2.0) * self.frequency_std_hz

    def pole(self, sample_rate_hz: float) -> float:
        """Discrete pole exp(-2 pi B / fs) of the tracker sampled at ``sample_rate_hz``."""
        fs = check_finite("sample_rate_hz", sample_rate_hz, unit="Hz", positive=True)
        return math.exp(-2.0 * math.pi * self.tracker_bandwidth_hz / fs)


IDEAL = NoiseSettings(enabled=False)

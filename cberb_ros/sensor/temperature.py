"""The device's temperature as the sensor sees it: a set value, a ramp or an input topic."""

from __future__ import annotations

from dataclasses import dataclass

from ..model.errors import ParameterError
from ..model.parameters import check_finite

__all__ = ["TemperatureSettings"]


@dataclass(frozen=True)
class TemperatureSettings:
    """Temperature of the device, its on-chip sensor, and what is done about it.

    Args:
        temperature_k: device temperature (K); with ``temperature_rate_k_per_s`` the value
            at the first sample.
        temperature_rate_k_per_s: a ramp, K/s from the first sample.
        temperature_input: gyro_sim takes the temperature from its ``temperature`` topic.
        temperature_sensor_noise_k: per-sample standard deviation of the on-chip sensor, K.
        temperature_compensation: the estimator inverts with the model at the sensed
            temperature instead of the reference one.
        mode_match_tracking: a tuning loop retunes the drive bias to hold the match.
        mode_match_tracking_bandwidth_hz: that loop's bandwidth, Hz.
    """

    temperature_k: float = 300.0
    temperature_rate_k_per_s: float = 0.0
    temperature_input: bool = False
    temperature_sensor_noise_k: float = 0.01
    temperature_compensation: bool = False
    mode_match_tracking: bool = False
    mode_match_tracking_bandwidth_hz: float = 0.1

    def __post_init__(self) -> None:
        for name in ("temperature_input", "temperature_compensation", "mode_match_tracking"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(
                    f"{name}={getattr(self, name)!r} is not a bool; allowed: True or False"
                )
        object.__setattr__(
            self,
            "temperature_k",
            check_finite("temperature_k", self.temperature_k, unit="K", positive=True),
        )
        object.__setattr__(
            self,
            "temperature_rate_k_per_s",
            check_finite("temperature_rate_k_per_s", self.temperature_rate_k_per_s, unit="K/s"),
        )
        object.__setattr__(
            self,
            "temperature_sensor_noise_k",
            check_finite(
                "temperature_sensor_noise_k",
                self.temperature_sensor_noise_k,
                unit="K",
                non_negative=True,
            ),
        )
        object.__setattr__(
            self,
            "mode_match_tracking_bandwidth_hz",
            check_finite(
                "mode_match_tracking_bandwidth_hz",
                self.mode_match_tracking_bandwidth_hz,
                unit="Hz",
                positive=True,
            ),
        )

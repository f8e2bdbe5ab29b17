"""The device at another temperature: Young's modulus and dimensions move, mass stays.

Table 1 holds at ``reference_temperature_k``. At T = T_ref + dT the modulus is
E (1 + tc_E dT) and every length (beam, body, electrode, gap, eccentricity) is
(1 + alpha dT) times its reference value, with the density scaled so that the mass stays the
same. The permittivity of the gap (vacuum) does not move. The electrostatic stiffness
eps A V^2 / (g - d)^3 does not depend on E, so the two modes, whose electrostatic shares
differ, have different temperature coefficients.

Defaults: silicon near room temperature. tc_E = -60 ppm/K, the figure silicon resonator
design works with (Hopcroft, Nix and Kenny, "What is the Young's modulus of silicon?",
J. Microelectromech. Syst. 19(2), 2010, review the modulus and its temperature dependence;
it is what makes an uncompensated silicon resonator drift by about -30 ppm/K). Linear
expansion 2.6 ppm/K at 300 K (Okada and Tokumaru, J. Appl. Phys. 56(2), 1984).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .errors import ParameterError
from .parameters import DeviceParameters, check_finite

__all__ = ["SILICON", "ThermalProperties", "device_at"]

_LENGTHS = (
    "beam_length",
    "beam_width",
    "beam_thickness",
    "body_length",
    "body_width",
    "body_thickness",
    "electrode_width",
    "gap",
    "eccentricity",
)
# A linear coefficient this large would change a length by 10 % over 100 K: not a solid.
_MAX_COEFFICIENT_PER_K = 1e-3


@dataclass(frozen=True)
class ThermalProperties:
    """Temperature coefficients of the device material.

    Args:
        youngs_modulus_tc_per_k: relative change of E per kelvin (1/K; silicon about -60e-6).
        thermal_expansion_per_k: linear expansion coefficient (1/K; silicon 2.6e-6).
        reference_temperature_k: temperature at which the DeviceParameters hold (K).
    """

    youngs_modulus_tc_per_k: float = -60e-6
    thermal_expansion_per_k: float = 2.6e-6
    reference_temperature_k: float = 300.0

    def __post_init__(self) -> None:
        for name in ("youngs_modulus_tc_per_k", "thermal_expansion_per_k"):
            v = check_finite(name, getattr(self, name), unit="1/K")
            if abs(v) > _MAX_COEFFICIENT_PER_K:
                raise ParameterError(
                    f"{name}={v:g} 1/K is not a solid's; allowed: |{name}| <= "
                    f"{_MAX_COEFFICIENT_PER_K:g} 1/K"
                )
            object.__setattr__(self, name, v)
        t = check_finite(
            "reference_temperature_k", self.reference_temperature_k, unit="K", positive=True
        )
        object.__setattr__(self, "reference_temperature_k", t)

    def modulus_factor(self, temperature_k: float) -> float:
        """E(T) / E(T_ref)."""
        return 1.0 + self.youngs_modulus_tc_per_k * (temperature_k - self.reference_temperature_k)

    def length_factor(self, temperature_k: float) -> float:
        """L(T) / L(T_ref)."""
        return 1.0 + self.thermal_expansion_per_k * (temperature_k - self.reference_temperature_k)


SILICON = ThermalProperties()


def device_at(
    device: DeviceParameters, thermal: ThermalProperties, temperature_k: float
) -> DeviceParameters:
    """The device re-dimensioned at ``temperature_k`` (the exact re-solve's input).

    Raises:
        ParameterError: a temperature that is not finite and positive, or one so far from
            the reference that the modulus or a length would not be positive.
    """
    t = check_finite("temperature_k", temperature_k, unit="K", positive=True)
    e_factor = thermal.modulus_factor(t)
    s = thermal.length_factor(t)
    if e_factor <= 0 or s <= 0:
        raise ParameterError(
            f"temperature_k={t:g} K is too far from the reference "
            f"{thermal.reference_temperature_k:g} K for these coefficients"
        )
    changes = {name: getattr(device, name) * s for name in _LENGTHS}
    changes["youngs_modulus"] = device.youngs_modulus * e_factor
    changes["density"] = device.density / s**3
    return dataclasses.replace(device, **changes)

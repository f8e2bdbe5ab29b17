"""Device parameters of the CBERB gyroscope (Table 1 of the paper), in SI units."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .errors import ParameterError

__all__ = ["DeviceParameters", "PARAMETER_UNITS", "check_finite", "parse_overrides"]


_LENGTH_RANGE = (1e-9, 1.0)


def _p(default: float, unit: str, doc: str, bounds: tuple[float, float] = _LENGTH_RANGE) -> Any:
    return field(default=default, metadata={"unit": unit, "doc": doc, "bounds": bounds})


@dataclass(frozen=True)
class DeviceParameters:
    """Geometry and material of the cantilever beam with an eccentric end rigid body.

    Axis 1 runs along the beam, sense motion v is along axis 2 (side electrode),
    drive motion w along axis 3 (bottom electrode). Defaults are Table 1 as printed.
    """

    beam_length: float = _p(400e-6, "m", "beam length L along axis 1")
    beam_width: float = _p(10e-6, "m", "beam section a along axis 2")
    beam_thickness: float = _p(10e-6, "m", "beam section b along axis 3")
    body_length: float = _p(100e-6, "m", "end body length L_M along axis 1")
    body_width: float = _p(200e-6, "m", "end body a_M along axis 2")
    body_thickness: float = _p(10e-6, "m", "end body b_M along axis 3")
    electrode_width: float = _p(10e-6, "m", "electrode width h (area h x L_M)")
    gap: float = _p(2e-6, "m", "electrode gap g at rest")
    eccentricity: float = _p(50e-6, "m", "distance e from beam tip to body centre of mass")
    youngs_modulus: float = _p(160e9, "Pa", "Young's modulus E", (1e6, 1e13))
    density: float = _p(2330.0, "kg/m^3", "mass density rho", (1.0, 1e5))
    permittivity: float = _p(8.854e-12, "F/m", "permittivity epsilon of the gap", (1e-12, 1e-6))

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(
                    f"{f.name}={value!r} is not a number; allowed: a finite positive "
                    f"value in {f.metadata['unit']}"
                )
            v = check_finite(f.name, float(value), unit=f.metadata["unit"], positive=True)
            lo, hi = f.metadata["bounds"]
            if not lo <= v <= hi:
                raise ParameterError(
                    f"{f.name}={v:g} {f.metadata['unit']} is not physical for a MEMS device; "
                    f"allowed: {lo:g} to {hi:g} {f.metadata['unit']}"
                )
            object.__setattr__(self, f.name, v)
        if self.eccentricity > self.body_length:
            raise ParameterError(
                f"eccentricity={self.eccentricity:g} m exceeds body_length="
                f"{self.body_length:g} m; allowed: 0 < eccentricity <= body_length"
            )
        if self.beam_length <= max(self.beam_width, self.beam_thickness):
            raise ParameterError(
                f"beam_length={self.beam_length:g} m is not longer than its section "
                f"({self.beam_width:g} x {self.beam_thickness:g} m); allowed: a slender beam, "
                "beam_length > beam_width and beam_thickness"
            )
        if self.gap >= self.beam_length:
            raise ParameterError(
                f"gap={self.gap:g} m is not small against beam_length={self.beam_length:g} m; "
                "allowed: gap < beam_length"
            )

    # Derived quantities (SI).
    @property
    def beam_mass_per_length(self) -> float:
        """Mass per unit length of the beam, kg/m."""
        return self.density * self.beam_width * self.beam_thickness

    @property
    def body_mass(self) -> float:
        """Mass M of the end rigid body, kg."""
        return self.density * self.body_length * self.body_width * self.body_thickness

    @property
    def body_inertias(self) -> tuple[float, float, float]:
        """Principal inertias (J11, J22, J33) of the end body about its centre of mass, kg m^2."""
        m = self.body_mass
        lm, am, bm = self.body_length, self.body_width, self.body_thickness
        return (m * (am**2 + bm**2) / 12, m * (lm**2 + bm**2) / 12, m * (lm**2 + am**2) / 12)

    @property
    def area_moment_sense(self) -> float:
        """Second moment of area for bending in v (about axis 3), m^4."""
        return self.beam_thickness * self.beam_width**3 / 12

    @property
    def area_moment_drive(self) -> float:
        """Second moment of area for bending in w (about axis 2), m^4."""
        return self.beam_width * self.beam_thickness**3 / 12

    @property
    def electrode_area(self) -> float:
        """Electrode area h x L_M, m^2."""
        return self.electrode_width * self.body_length

    def with_overrides(self, overrides: Mapping[str, float]) -> DeviceParameters:
        """Return a copy with fields replaced by name; unknown names are an error."""
        known = {f.name for f in dataclasses.fields(self)}
        for name in overrides:
            if name not in known:
                raise ParameterError(
                    f"unknown device parameter {name!r}; allowed: {', '.join(sorted(known))}"
                )
        return dataclasses.replace(self, **dict(overrides))

    def as_dict(self) -> dict[str, float]:
        """Field name to value, SI units."""
        return dataclasses.asdict(self)


PARAMETER_UNITS: dict[str, str] = {
    f.name: f.metadata["unit"] for f in dataclasses.fields(DeviceParameters)
}


def check_finite(
    name: str,
    value: float,
    *,
    unit: str = "",
    positive: bool = False,
    non_negative: bool = False,
) -> float:
    """Validate one scalar; raise ParameterError naming it and the allowed range."""
    suffix = f" {unit}" if unit else ""
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name}={value!r} is not a number") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name}={value!r} is not finite; allowed: a finite number{suffix}")
    if positive and v <= 0:
        raise ParameterError(f"{name}={v:g}{suffix} must be positive; allowed: > 0{suffix}")
    if non_negative and v < 0:
        raise ParameterError(f"{name}={v:g}{suffix} must not be negative; allowed: >= 0{suffix}")
    return v


def parse_overrides(items: list[str] | None) -> dict[str, float]:
    """Parse ``NAME=VALUE`` strings (the CLI's ``--set``) into a mapping of floats."""
    out: dict[str, float] = {}
    known = set(PARAMETER_UNITS)
    for item in items or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"--set {item!r} is not NAME=VALUE")
        if name not in known:
            raise ParameterError(
                f"unknown device parameter {name!r}; allowed: {', '.join(sorted(known))}"
            )
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(
                f"{name}={text!r} is not a number; allowed: a finite positive value in "
                f"{PARAMETER_UNITS[name]}"
            ) from None
        out[name] = check_finite(name, value, unit=PARAMETER_UNITS[name], positive=True)
    return out

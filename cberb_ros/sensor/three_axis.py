"""The three-axis unit: one CBERB gyro per body axis, each its own device, point and stream.

``sensitive_axis: xyz`` builds three ``FmGyroSimulator`` s. Everything a gyro draws derives
from the one ``seed`` through ``numpy.random.SeedSequence(seed, spawn_key=(i, purpose))``,
axis i = 0, 1, 2 for x, y, z:

==========  ===================================================================
purpose     what it seeds
==========  ===================================================================
0           the gyro's trackers (white noise of both modes, the common drift)
1           its error sources (bias references, its temperature-sensor noise)
2           its device: each length field of ``DeviceParameters`` (the nine in m)
            times 1 + ``device_spread`` N(0, 1), one draw per field in field order
3           its two misalignment angles, ``misalignment_std_rad`` N(0, 1) each
==========  ===================================================================

so one seed reproduces the unit, the axes' streams are independent, and none of them is
the one-axis gyro's (``default_rng(seed)`` and ``(seed, 1)``, unchanged). Material fields
(E, density, permittivity) do not spread: they are one wafer's.

Each gyro has its own operating point at the common biases: with ``mode_match`` its own
matched drive voltage; pull-in, the matching itself and the carrier amplitudes are checked
per axis and a device that cannot run is refused naming its axis.

Misalignment is a small-angle (first-order) matrix M = I + m: gyro i measures
w_i + m_ij w_j + m_ik w_k of the body rate w, with j < k the other two axes. The six angles
are ``misalignment_rad`` (x toward y, x toward z, y toward x, y toward z, z toward x, z
toward y) plus the drawn ones. The unit has one temperature sensor (the x gyro's reading,
published on ``imu/temperature``): every gyro inverts at it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..interfaces import AXES
from ..model.errors import CberbError, ParameterError
from ..model.parameters import DeviceParameters
from ..model.reduced import OperatingPoint
from ..model.thermal import SILICON, ThermalProperties
from .errors import build_error_model
from .measurement import FmGyroSimulator, Measurement, Sample
from .noise import NoiseSettings
from .operating import build_operating_point
from .settings import device_from
from .temperature import TemperatureSettings

__all__ = [
    "LENGTH_FIELDS",
    "PURPOSE_DEVICE",
    "PURPOSE_ERRORS",
    "PURPOSE_MISALIGNMENT",
    "PURPOSE_TRACKERS",
    "AxesSetup",
    "ThreeAxisGyro",
    "ThreeAxisSample",
    "axes_setup",
    "axis_seed",
    "check_axes",
    "gyro_rates",
    "misalignment_matrix",
    "spread_device",
]

PURPOSE_TRACKERS = 0
PURPOSE_ERRORS = 1
PURPOSE_DEVICE = 2
PURPOSE_MISALIGNMENT = 3
LENGTH_FIELDS = tuple(
    f.name for f in dataclasses.fields(DeviceParameters) if f.metadata["unit"] == "m"
)
Matrix = tuple[tuple[float, float, float], ...]


def axis_seed(seed: int | None, axis: int) -> np.random.SeedSequence:
    """The root SeedSequence of gyro ``axis`` (0, 1, 2): ``(seed, spawn_key=(axis,))``.

    Its children 0 and 1 are the gyro's trackers and error sources (``FmGyroSimulator``).
    None: fresh entropy (one draw shared by the three axes).
    """
    return np.random.SeedSequence(seed, spawn_key=(axis,))


def _draws(seed: int | None, axis: int, purpose: int, n: int) -> NDArray[np.float64]:
    seq = np.random.SeedSequence(seed, spawn_key=(axis, purpose))
    return np.random.default_rng(seq).standard_normal(n)


def spread_device(
    device: DeviceParameters, spread: float, seed: int, axis: int
) -> DeviceParameters:
    """Gyro ``axis``'s device: each length field times 1 + spread N(0, 1) (see the module).

    Raises:
        ParameterError: a drawn device outside ``DeviceParameters``' bounds.
    """
    if spread == 0.0:
        return device
    z = _draws(seed, axis, PURPOSE_DEVICE, len(LENGTH_FIELDS))
    scaled = {
        name: getattr(device, name) * (1.0 + spread * float(zi))
        for name, zi in zip(LENGTH_FIELDS, z, strict=True)
    }
    return device.with_overrides(scaled)


def misalignment_matrix(angles_rad: Sequence[float], std_rad: float, seed: int | None) -> Matrix:
    """M = I + m of the given six angles plus ``std_rad`` N(0, 1) draws (see the module)."""
    if len(angles_rad) != 6:
        raise ParameterError(f"misalignment_rad has {len(angles_rad)} values; allowed: 6")
    rows = []
    for i in range(3):
        others = [j for j in range(3) if j != i]
        z = _draws(seed, i, PURPOSE_MISALIGNMENT, 2) if std_rad > 0 else np.zeros(2)
        row = [0.0, 0.0, 0.0]
        row[i] = 1.0
        for n, j in enumerate(others):
            row[j] = float(angles_rad[2 * i + n]) + std_rad * float(z[n])
        rows.append((row[0], row[1], row[2]))
    return tuple(rows)


@dataclass(frozen=True)
class AxesSetup:
    """The three gyros' devices, operating points and the misalignment matrix."""

    devices: tuple[DeviceParameters, ...]
    ops: tuple[OperatingPoint, ...]
    misalignment: Matrix
    seed: int = 0  # what drew the devices and the misalignment
    device_spread: float = 0.0

    def angles_rad(self, axis: int) -> tuple[float, float]:
        """Gyro ``axis``'s two misalignment angles, toward the other axes in order."""
        row = self.misalignment[axis]
        j, k = (a for a in range(3) if a != axis)
        return row[j], row[k]


def _named(axis: str, exc: CberbError, extra: str = "") -> CberbError:
    text = " ".join(str(exc).split())
    return type(exc)(f"axis {axis}{extra}: {text}")


def axes_setup(values: Mapping[str, Any]) -> AxesSetup:
    """The unit of these setting values (device fields, biases, spread, seed, misalignment).

    Raises:
        PullInError, ParameterError: a gyro that cannot run, the message naming its axis.
    """
    base = device_from(values)
    spread = float(values.get("device_spread", 0.0))
    seed = int(values.get("seed", 0))
    extra = f" (device_spread={spread:g}, seed={seed})" if spread else ""
    devices, ops = [], []
    for i, a in enumerate(AXES):
        try:
            dev = spread_device(base, spread, seed, i)
            op = build_operating_point(
                dev,
                vdc_drive=float(values["vdc_drive"]),
                vdc_sense=float(values["vdc_sense"]),
                mode_match=bool(values["mode_match"]),
                quality_factor=float(values["quality_factor"]),
            )
        except CberbError as exc:
            raise _named(a, exc, extra) from None
        devices.append(dev)
        ops.append(op)
    m = misalignment_matrix(
        tuple(values.get("misalignment_rad", (0.0,) * 6)),
        float(values.get("misalignment_std_rad", 0.0)),
        seed,
    )
    return AxesSetup(tuple(devices), tuple(ops), m, seed=seed, device_spread=spread)


def check_axes(
    setup: AxesSetup,
    noise: NoiseSettings,
    thermal: ThermalProperties,
    temperature: TemperatureSettings,
    sample_rate_hz: float,
) -> None:
    """Every gyro's error sources are valid (its carrier amplitudes against its own gap)."""
    for a, op in zip(AXES, setup.ops, strict=True):
        try:
            build_error_model(op, noise, thermal, temperature, sample_rate_hz)
        except CberbError as exc:
            raise _named(a, exc) from None


def gyro_rates(m: Matrix, wx: float, wy: float, wz: float) -> tuple[float, float, float]:
    """The rate on each gyro's axis of the body rate (wx, wy, wz): M w, in plain floats."""
    return (
        wx + (m[0][1] * wy + m[0][2] * wz),
        wy + (m[1][0] * wx + m[1][2] * wz),
        wz + (m[2][0] * wx + m[2][1] * wy),
    )


def _gyro_rate_arrays(m: Matrix, w: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """``gyro_rates`` over (n, 3) body rates, the same operations (bit for bit)."""
    x, y, z = w[:, 0], w[:, 1], w[:, 2]
    return [
        x + (m[0][1] * y + m[0][2] * z),
        y + (m[1][0] * x + m[1][2] * z),
        z + (m[2][0] * x + m[2][1] * y),
    ]


class ThreeAxisSample(NamedTuple):
    """One sample of the unit: the three gyros' samples (x, y, z)."""

    x: Sample
    y: Sample
    z: Sample

    @property
    def temperature_k(self) -> float:
        """The unit's sensed temperature (one sensor)."""
        return self.x.temperature_k


class ThreeAxisGyro:
    """Three gyros on the body axes; ``step`` and ``simulate`` as ``FmGyroSimulator``'s.

    The per-sample path is three scalar ``FmGyroSimulator.step`` calls and the misalignment
    in plain floats; ``simulate`` runs each gyro's vectorised path. For one seed the two
    give the same frequencies, whirl and estimates bit for bit, however the samples are
    split between calls.

    Args:
        setup: devices, operating points and misalignment (``axes_setup``).
        noise: error sources, common to the three gyros.
        sample_rate_hz: sample rate, Hz.
        seed: the unit's seed (None: fresh entropy); see the module for what it seeds.
        thermal: the material's temperature coefficients.
        temperature: temperature settings, common to the three gyros.
    """

    def __init__(
        self,
        setup: AxesSetup,
        noise: NoiseSettings | None = None,
        *,
        sample_rate_hz: float = 200.0,
        seed: int | None = 0,
        thermal: ThermalProperties = SILICON,
        temperature: TemperatureSettings | None = None,
    ) -> None:
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            raise ParameterError(f"seed={seed!r}; allowed: an integer >= 0 or None")
        root = int(np.random.SeedSequence(seed).entropy)  # type: ignore[arg-type]
        gyros = []
        for i, (a, op) in enumerate(zip(AXES, setup.ops, strict=True)):
            try:
                gyros.append(
                    FmGyroSimulator(
                        op,
                        noise,
                        sample_rate_hz=sample_rate_hz,
                        seed=axis_seed(root, i),
                        thermal=thermal,
                        temperature=temperature,
                        sensitive_axis=a,
                    )
                )
            except CberbError as exc:
                raise _named(a, exc) from None
        self.gyros: tuple[FmGyroSimulator, ...] = tuple(gyros)
        self._setup = setup
        self._m = setup.misalignment

    @property
    def setup(self) -> AxesSetup:
        return self._setup

    @property
    def sample_rate_hz(self) -> float:
        return self.gyros[0].sample_rate_hz

    def retune(
        self,
        *,
        setup: AxesSetup | None = None,
        noise: NoiseSettings | None = None,
        sample_rate_hz: float | None = None,
        temperature: TemperatureSettings | None = None,
    ) -> None:
        """``FmGyroSimulator.retune`` on every gyro; a new setup gives each its own point."""
        if setup is not None:
            self._setup = setup
            self._m = setup.misalignment
        for i, g in enumerate(self.gyros):
            g.retune(
                op=None if setup is None else setup.ops[i],
                noise=noise,
                sample_rate_hz=sample_rate_hz,
                temperature=temperature,
            )

    def set_temperature(self, temperature_k: float) -> None:
        """The unit's temperature from now on (every gyro)."""
        for g in self.gyros:
            g.set_temperature(temperature_k)

    def step(
        self,
        wx: float,
        wy: float,
        wz: float,
        acceleration_m_s2: tuple[float, float, float] | None = None,
    ) -> ThreeAxisSample:
        """One sample at this body rate (rad/s) and specific force (m/s^2, sensor frame;
        each gyro feels it in its own device frame)."""
        gx, gy, gz = self.gyros
        rx, ry, rz = gyro_rates(self._m, float(wx), float(wy), float(wz))
        a = acceleration_m_s2
        sx = gx.step(rx, a)
        t = sx.temperature_k
        return ThreeAxisSample(sx, gy.step(ry, a, sensed_k=t), gz.step(rz, a, sensed_k=t))

    def simulate(
        self, body_rate_rad_s: ArrayLike, acceleration_m_s2: ArrayLike | None = None
    ) -> tuple[Measurement, ...]:
        """Samples at every body rate of an (n, 3) array; one Measurement per gyro.

        ``acceleration_m_s2``: as for ``FmGyroSimulator.simulate``, felt by every gyro.
        """
        w = np.asarray(body_rate_rad_s, dtype=float)
        if w.ndim != 2 or w.shape[1] != 3:
            raise ParameterError(
                f"body_rate_rad_s has shape {w.shape}; allowed: (n, 3), one row per sample"
            )
        if not np.all(np.isfinite(w)):
            bad = w[~np.isfinite(w)].flat[0]
            raise ParameterError(f"rate_rad_s={bad!r} is not finite; allowed: a finite rate")
        rates = _gyro_rate_arrays(self._m, w)
        a = acceleration_m_s2
        mx = self.gyros[0].simulate(rates[0], a)
        sensed = mx.temperature_k
        return (
            mx,
            self.gyros[1].simulate(rates[1], a, sensed_k=sensed),
            self.gyros[2].simulate(rates[2], a, sensed_k=sensed),
        )

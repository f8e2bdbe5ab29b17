"""The paper's Figs. 2 to 7 (PNG and CSV) and the reproduction table."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from .model import (
    DeviceParameters,
    OperatingPoint,
    coupled_frequencies,
    exact_pull_in_voltage,
    instability_region,
    mode_matched_point,
    split_slope_hz_per_rad_s,
)

PAPER_PULL_IN_V = 35.263
FIG45_BIAS = {"fig4": (0.0, 0.0), "fig5": (10.0, 5.0)}  # (drive, sense) V
GYRO_OMEGA_MAX_RAD_S = 1.5e5
SPLIT_OMEGA_MAX_RAD_S = 2.0e4
BIAS_POINTS = 241
RATE_POINTS = 2001
N_MODES_FIG3 = 4


def _progress(total: int, enabled: bool, desc: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, disable=not enabled, unit="pt", leave=False)


def _write_csv(path: Path, header: list[str], columns: Iterable[np.ndarray]) -> None:
    cols = [np.asarray(c, dtype=float) for c in columns]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(*cols, strict=True):
            w.writerow([f"{v:.12g}" for v in row])


def _bias_sweep(
    device: DeviceParameters, n_modes: int, mode_index: int, progress: bool, desc: str
) -> dict[str, np.ndarray]:
    """Uncoupled frequency of mode ``mode_index`` vs bias, each direction, 0 to pull-in."""
    base = OperatingPoint(device, n_modes=n_modes)
    out: dict[str, np.ndarray] = {}
    bar = _progress(2 * BIAS_POINTS, progress, desc)
    for direction, vpi in (("sense", base.sense.pull_in_v), ("drive", base.drive.pull_in_v)):
        # Denser near pull-in, where the frequency falls to zero.
        s = np.linspace(0.0, 1.0, BIAS_POINTS)
        volts = vpi * (1.0 - (1.0 - s) ** 2) * (1 - 1e-9)
        freqs = np.empty_like(volts)
        for i, v in enumerate(volts):
            kw = {"vdc_sense": v} if direction == "sense" else {"vdc_drive": v}
            op = base.with_bias(**kw)
            freqs[i] = op.uncoupled_frequencies_hz(direction)[mode_index]
            bar.update(1)
        out[f"{direction}_v"] = volts
        out[f"{direction}_hz"] = freqs
    bar.close()
    return out


def _plot_bias(path: Path, data: dict[str, np.ndarray], title: str, ylabel: str) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(data["drive_v"], data["drive_hz"] / 1e3, "-", label="drive (w)")
    ax.plot(data["sense_v"], data["sense_hz"] / 1e3, "--", label="sense (v)")
    ax.set_xlabel("DC bias voltage (V)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_gyro(path: Path, op: OperatingPoint, omega: np.ndarray, title: str) -> None:
    import matplotlib.pyplot as plt

    sweep = coupled_frequencies(op, omega)
    fig, ax = plt.subplots(figsize=(6, 4))
    st = sweep.stable
    ax.plot(omega / 1e3, np.where(st, sweep.lower_hz, np.nan) / 1e3, "-", label="lower branch")
    ax.plot(omega / 1e3, np.where(st, sweep.upper_hz, np.nan) / 1e3, "-", label="upper branch")
    for lo, hi in instability_region(op):
        ax.axvspan(
            lo / 1e3,
            min(hi, omega[-1]) / 1e3,
            color="red",
            alpha=0.15,
            label="unstable (divergence)",
        )
    ax.set_xlabel("spin rate Omega (krad/s)")
    ax.set_ylabel("natural frequency (kHz)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_split(path: Path, curves: list[tuple[str, np.ndarray, np.ndarray]], title: str) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for label, omega, split in curves:
        ax.plot(omega, split, label=label)
    ax.set_xlabel("spin rate Omega (rad/s)")
    ax.set_ylabel("frequency split f_upper - f_lower (Hz)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_figures(
    out: str | Path, device: DeviceParameters | None = None, *, progress: bool = True
) -> list[Path]:
    """Write fig2..fig7 as PNG and CSV into ``out``; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    device = device or DeviceParameters()
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def done(*paths: Path) -> None:
        written.extend(paths)

    # Figs. 2 and 3: first and second uncoupled frequency vs DC bias.
    for name, n_modes, index, label in (
        ("fig2", 1, 0, "first"),
        ("fig3", N_MODES_FIG3, 1, "second"),
    ):
        data = _bias_sweep(device, n_modes, index, progress, f"{name} bias sweep")
        csv_path = out_dir / f"{name}_{label}_frequency_vs_bias.csv"
        _write_csv(
            csv_path,
            ["sense_v", "sense_hz", "drive_v", "drive_hz"],
            [data["sense_v"], data["sense_hz"], data["drive_v"], data["drive_hz"]],
        )
        png = out_dir / f"{name}_{label}_frequency_vs_bias.png"
        _plot_bias(
            png,
            data,
            f"Fig. {name[-1]}: {label} natural frequency vs DC bias "
            f"({n_modes} mode{'s' if n_modes > 1 else ''})",
            "frequency (kHz)",
        )
        done(png, csv_path)

    # Figs. 4 and 5: gyroscopic frequencies vs spin rate.
    omega = np.linspace(0.0, GYRO_OMEGA_MAX_RAD_S, RATE_POINTS)
    bar = _progress(2, progress, "figs 4-5 rate sweeps")
    for name, (vd, vs) in FIG45_BIAS.items():
        op = OperatingPoint(device, vd, vs)
        sweep = coupled_frequencies(op, omega)
        csv_path = out_dir / f"{name}_gyroscopic_frequencies.csv"
        _write_csv(
            csv_path,
            ["omega_rad_s", "lower_hz", "upper_hz", "stable"],
            [omega, sweep.lower_hz, sweep.upper_hz, sweep.stable.astype(float)],
        )
        png = out_dir / f"{name}_gyroscopic_frequencies.png"
        _plot_gyro(
            png,
            op,
            omega,
            f"Fig. {name[-1]}: gyroscopic frequencies, V_drive={vd:g} V, V_sense={vs:g} V",
        )
        done(png, csv_path)
        bar.update(1)
    bar.close()

    # Figs. 6 and 7: frequency split vs spin rate (plus the mode-matched point, ours).
    omega = np.linspace(0.0, SPLIT_OMEGA_MAX_RAD_S, RATE_POINTS)
    matched = mode_matched_point(device, vdc_sense=0.0)
    for name, (vd, vs) in (("fig6", FIG45_BIAS["fig4"]), ("fig7", FIG45_BIAS["fig5"])):
        op = OperatingPoint(device, vd, vs)
        split = coupled_frequencies(op, omega).split_hz
        csv_path = out_dir / f"{name}_frequency_split.csv"
        m_split = coupled_frequencies(matched, omega).split_hz
        _write_csv(
            csv_path, ["omega_rad_s", "split_hz", "matched_split_hz"], [omega, split, m_split]
        )
        png = out_dir / f"{name}_frequency_split.png"
        curves = [
            (f"V_drive={vd:g} V, V_sense={vs:g} V", omega, split),
            (f"mode-matched (V_drive={matched.vdc_drive:.4g} V, V_sense=0 V)", omega, m_split),
        ]
        _plot_split(png, curves, f"Fig. {name[-1]}: frequency split")
        done(png, csv_path)
    return written


def reproduction_table(device: DeviceParameters | None = None) -> list[dict[str, str]]:
    """Paper figure or number, ours, and the command that regenerates ours."""
    device = device or DeviceParameters()
    e169 = DeviceParameters(youngs_modulus=169e9)
    op = OperatingPoint(device)
    op169 = OperatingPoint(e169)
    op45 = OperatingPoint(device, 10.0, 5.0)
    matched = mode_matched_point(device, vdc_sense=0.0)
    zero = coupled_frequencies(op, 0.0)
    zero45 = coupled_frequencies(op45, 0.0)
    region = instability_region(op)
    onset = region[0][0] if region else math.inf
    slope_m = float(split_slope_hz_per_rad_s(matched, 1.0))
    slope_6 = float(split_slope_hz_per_rad_s(op, 1000.0))
    slope_7 = float(split_slope_hz_per_rad_s(op45, 1000.0))
    op4 = OperatingPoint(device, n_modes=N_MODES_FIG3)
    vpi4 = op4.sense.pull_in_v
    f2_rest = op4.uncoupled_frequencies_hz("sense")[1]
    f2_near = op4.with_bias(vdc_sense=0.999 * vpi4).uncoupled_frequencies_hz("sense")[1]
    f2_drop_pct = (1 - f2_near / f2_rest) * 100
    dev169_pct = (op169.sense.pull_in_v / PAPER_PULL_IN_V - 1) * 100
    rows = [
        (
            "Pull-in voltage, Table 1 (E = 160 GPa)",
            "35.263 V",
            f"{op.sense.pull_in_v:.4f} V sense, {op.drive.pull_in_v:.4f} V drive",
            "cberb pull-in",
        ),
        (
            "Pull-in voltage, E = 169 GPa",
            "35.263 V",
            f"{op169.sense.pull_in_v:.4f} V ({dev169_pct:+.3f} %)",
            "cberb pull-in --set youngs_modulus=169e9",
        ),
        (
            "Pull-in, beam-theory limit (n -> inf), E = 160 GPa",
            "-",
            f"{exact_pull_in_voltage(device, 'sense'):.4f} V",
            "cberb pull-in --modes 8",
        ),
        (
            "Fig. 2: first frequency at 0 V (sense < drive)",
            "not tabulated",
            f"{float(zero.lower_hz):.1f} Hz sense, {float(zero.upper_hz):.1f} Hz drive",
            "cberb modes",
        ),
        (
            "Fig. 2: frequency falls to zero at pull-in",
            "yes",
            "yes (f ~ (1 - V/V_PI)^(1/4))",
            "cberb figures --out docs/figures",
        ),
        (
            "Fig. 3: second frequency barely changes to pull-in",
            "insignificant reduction",
            f"sense {f2_drop_pct:.3f} % lower at 0.999 V_PI ({N_MODES_FIG3} modes)",
            f"cberb modes --modes {N_MODES_FIG3} --vdc-sense {0.999 * vpi4:.4f}",
        ),
        (
            "Fig. 4: branches diverge from unequal values at 0 V",
            "yes",
            f"split {float(zero.split_hz):.2f} Hz at rest, grows with Omega",
            "cberb frequencies --omega 0 1e4",
        ),
        (
            "Fig. 5: biased 10 V / 5 V branches approach",
            "yes",
            f"split {float(zero45.split_hz):.2f} Hz at rest",
            "cberb frequencies --vdc-drive 10 --vdc-sense 5 --omega 0",
        ),
        (
            "Figs. 6/7: higher split slope at 10 V / 5 V",
            "Fig. 7 steeper",
            f"{slope_7:.4f} vs {slope_6:.4f} Hz per rad/s at 1000 rad/s",
            "cberb figures --out docs/figures",
        ),
        (
            "Mode-matched split slope (ours)",
            "~1/pi Hz per rad/s (notes)",
            f"{slope_m:.4f} Hz per rad/s at V_drive={matched.vdc_drive:.4f} V",
            "cberb match --vdc-sense 0",
        ),
        (
            "Instability onset at 0 V (ours)",
            "~1e5 rad/s (notes)",
            f"{onset:.5g} rad/s",
            "cberb stability",
        ),
    ]
    return [dict(zip(("quantity", "paper", "ours", "command"), r, strict=True)) for r in rows]

"""Benchmark: vectorised frequency sweep and inversion against per-rate eigenvalues.

Baseline measured in the same run: scipy.linalg.eigvals of the 4x4 state matrix, one rate
at a time (the obvious way to compute the gyroscopic frequencies). Targets: the vectorised
path at least 100 times faster per rate; device set-up (mode shapes, statics) under 50 ms.

Measurement model: ``FmGyroSimulator.simulate`` (noise on, a 2 rad/s sine at 1 kHz) against
the same simulator's ``step``, one sample per call (the node's path), in the same run; the
two must give the same samples bit for bit. Target: at least 200 000 samples/s.

    python bench/bench_physics.py [--rates 1000000] [--baseline-rates 20000]
                                  [--samples 400000] [--baseline-samples 5000] [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import scipy.linalg
from _timing import best_of  # bench/ is on sys.path when run as a script

from cberb_ros.model import (
    DeviceParameters,
    OperatingPoint,
    coupled_frequencies,
    invert_rate,
    mode_matched_point,
    whirl_sign,
)
from cberb_ros.model.modes import _exact_modes_cached
from cberb_ros.sensor import FmGyroSimulator, NoiseSettings

SIMULATE_TARGET_SAMPLES_PER_S = 200_000.0


def _state_matrix(op: OperatingPoint, omega: float) -> np.ndarray:
    c = op.coefficients
    w = omega * op.time_ref_s
    m = np.diag([c.m_p, c.m_q])
    k = np.diag([c.k_p - w**2 * c.a_p, c.k_q - w**2 * c.a_q])
    g = np.array([[0.0, -w * c.g], [w * c.g, 0.0]])
    minv = np.linalg.inv(m)
    return np.block([[np.zeros((2, 2)), np.eye(2)], [-minv @ k, -minv @ g]])


def baseline_per_rate(op: OperatingPoint, omega: np.ndarray) -> np.ndarray:
    out = np.empty((omega.size, 2))
    scale = 1.0 / (2 * np.pi * op.time_ref_s)
    for i, w in enumerate(omega):
        ev = scipy.linalg.eigvals(_state_matrix(op, float(w)))
        im = np.sort(np.abs(ev.imag))
        out[i] = im[::2] * scale
    return out


def _sine(n: int) -> np.ndarray:
    """A 2 rad/s sine of 2 pi s period sampled at 1 kHz: the rate changes every sample."""
    return np.asarray(2.0 * np.sin(np.arange(n) / 1000.0))


def _simulator(op: OperatingPoint, seed: int) -> FmGyroSimulator:
    return FmGyroSimulator(op, NoiseSettings(), sample_rate_hz=1000.0, seed=seed)


def simulate_throughput(op: OperatingPoint, n: int, baseline_n: int) -> dict[str, float | bool]:
    """Samples per second of ``simulate`` and of the ``step`` baseline, and their agreement."""
    rates = _sine(n)
    sim = _simulator(op, 0)
    sim.simulate(rates[:1000])  # warm-up: the lazy scipy import, caches
    t_sim = best_of(lambda: sim.simulate(rates), 3)
    stepper = _simulator(op, 0)
    base = rates[:baseline_n]
    t_step = best_of(lambda: [stepper.step(float(r)) for r in base], 2)

    # The baseline computes the same thing: the same samples from the same seed.
    check = rates[:2000]
    block = _simulator(op, 1).simulate(check)
    one = _simulator(op, 1)
    steps = [one.step(float(r)) for r in check]
    identical = all(
        np.array_equal(getattr(block, name), [getattr(s, name) for s in steps])
        for name in ("lower_hz", "upper_hz", "whirl", "rate_estimate_rad_s", "valid")
    )
    sim_per_s = n / t_sim
    step_per_s = baseline_n / t_step
    return {
        "simulate_samples": n,
        "simulate_samples_per_s": sim_per_s,
        "baseline_step_samples_per_s": step_per_s,
        "simulate_speedup_vs_step": sim_per_s / step_per_s,
        "simulate_equals_step": identical,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", type=int, default=1_000_000)
    ap.add_argument("--baseline-rates", type=int, default=20_000)
    ap.add_argument("--samples", type=int, default=400_000, help="samples per simulate call")
    ap.add_argument("--baseline-samples", type=int, default=5_000, help="step() calls timed")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    op = mode_matched_point(DeviceParameters(), vdc_sense=5.0)
    omega = rng.uniform(-35.0, 35.0, args.rates)
    t_base = best_of(lambda: baseline_per_rate(op, omega[: args.baseline_rates]), 2)
    base_per_s = args.baseline_rates / t_base

    # Agreement of the two paths on the baseline subset.
    ref = baseline_per_rate(op, omega[:2000])
    sw = coupled_frequencies(op, omega[:2000])
    max_rel = float(np.max(np.abs(np.stack([sw.lower_hz, sw.upper_hz], 1) - ref) / ref))

    t_sweep = best_of(lambda: coupled_frequencies(op, omega), 3)
    sweep = coupled_frequencies(op, omega)
    whirl = whirl_sign(op, omega)
    t_inv = best_of(lambda: invert_rate(op, sweep.lower_hz, sweep.upper_hz, whirl), 3)

    def setup() -> None:
        _exact_modes_cached.cache_clear()
        OperatingPoint(DeviceParameters(youngs_modulus=float(rng.uniform(150e9, 170e9))), 3.0, 4.0)

    t_setup = best_of(setup, 5)
    measurement = simulate_throughput(op, args.samples, args.baseline_samples)
    result = {
        "rates": args.rates,
        "baseline_eigvals_rates_per_s": base_per_s,
        "sweep_rates_per_s": args.rates / t_sweep,
        "inversion_rates_per_s": args.rates / t_inv,
        "sweep_speedup": (args.rates / t_sweep) / base_per_s,
        "sweep_plus_inversion_speedup": (args.rates / (t_sweep + t_inv)) / base_per_s,
        "sweep_1e6_s": t_sweep * 1e6 / args.rates,
        "setup_ms": t_setup * 1e3,
        "max_rel_diff_vs_eigvals": max_rel,
        **measurement,
        "targets": {
            "speedup_min": 100.0,
            "setup_ms_max": 50.0,
            "simulate_samples_per_s_min": SIMULATE_TARGET_SAMPLES_PER_S,
        },
    }
    result["pass"] = bool(
        result["sweep_plus_inversion_speedup"] >= 100
        and result["setup_ms"] < 50
        and measurement["simulate_samples_per_s"] >= SIMULATE_TARGET_SAMPLES_PER_S
        and measurement["simulate_equals_step"]
    )
    if args.json:
        print(json.dumps(result))
        return
    for k, v in result.items():
        print(f"{k:32s} {v:.4g}" if isinstance(v, float) else f"{k:32s} {v}")


if __name__ == "__main__":
    main()

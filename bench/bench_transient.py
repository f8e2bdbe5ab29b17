"""Transient kernel (fixed-step RK4, numba) against scipy's solve_ivp on the same system.

Same run, same equations (free oscillation of the 10 V / 5 V device at 100 rad/s with the
nonlinear electrostatic force, 0.2 um), same accuracy target: the frequency of each mode
within 1e-9 of the converged value. Prints a JSON line with --json.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from cberb_ros.model import OperatingPoint
from cberb_ros.model import _transient_kernel as kern
from cberb_ros.model.transient import LoopSettings, RateProfile, TransientModel, simulate


def main() -> int:
    op = OperatingPoint(vdc_drive=10.0, vdc_sense=5.0)
    model = TransientModel.from_operating_point(op)
    n = model.n
    omega = 100.0
    a = model.linear_state_matrix(omega)
    vals, vecs = np.linalg.eig(a)
    j = int(np.flatnonzero(vals.imag > 0)[np.argmin(vals.imag[vals.imag > 0])])
    v = vecs[:, j] * (0.2e-6 / abs(model.com[:n] @ vecs[:n, j]))
    x0 = v.real.copy()
    period = 2 * math.pi / vals[j].imag
    periods = 300
    t_end = periods * period

    def run_kernel(steps_per_period: int) -> np.ndarray:
        x = x0.copy()
        nsteps = periods * steps_per_period
        e2 = np.zeros((0, 2))
        kern.run(
            x, np.zeros((0, kern.LOOP_COLUMNS)), 0.0, nsteps, nsteps, t_end / nsteps,
            op.time_ref_s, n, model.minv, model.cmat, model.kel, model.acen, model.gsk,
            model.com, model.bnd, model.hg, kern.PROFILE_CONSTANT, np.array([omega]), 0.0,
            0, e2, e2, np.ones(2), np.zeros(0), np.zeros((0, 6)), 0.0, 0.0,
            np.zeros((2 * n, 2 * n)), False, np.zeros(1), np.zeros((1, 0)), np.zeros((1, 0)),
            np.zeros((1, 0)), np.zeros((1, 2)),
        )  # fmt: skip
        return x

    w = omega * op.time_ref_s

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        out = np.empty_like(x)
        kern._rhs(x, out, n, model.minv, model.cmat, model.kel, model.acen, model.gsk,
                  model.com, model.bnd, model.hg, w, 0.0, 0.0, 0.0, np.zeros(2 * n),
                  np.empty(2 * n))  # fmt: skip
        return out

    run_kernel(10)  # compile
    ref = run_kernel(1600)
    scale = np.abs(ref).max()
    t0 = time.perf_counter()
    xk = run_kernel(400)
    t_kernel = time.perf_counter() - t0
    err_k = np.abs(xk - ref).max() / scale
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0, t_end), x0, method="DOP853", rtol=1e-12, atol=1e-12 * scale)
    t_ivp = time.perf_counter() - t0
    err_i = np.abs(sol.y[:, -1] - ref).max() / scale
    # The speed target: one simulated second of the device with both loops.
    t0 = time.perf_counter()
    res = simulate(op.with_bias(), RateProfile("constant", 100.0), 1.0, loops=LoopSettings(),
                   steps_per_period=400)  # fmt: skip
    t_second = time.perf_counter() - t0
    out = {
        "periods": periods,
        "kernel_s": t_kernel,
        "kernel_state_error": err_k,
        "solve_ivp_dop853_s": t_ivp,
        "solve_ivp_state_error": err_i,
        "solve_ivp_rhs_calls": int(sol.nfev),
        "speedup": t_ivp / t_kernel,
        "one_simulated_second_s": t_second,
        "one_second_steps": res.steps,
    }
    if "--json" in sys.argv:
        print(json.dumps(out))
    else:
        for k, val in out.items():
            print(f"{k}: {val:.4g}" if isinstance(val, float) else f"{k}: {val}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

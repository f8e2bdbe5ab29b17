"""Transient kernel (fixed-step RK4, numba) against scipy's solve_ivp, tolerance-matched.

Same run, same equations (free oscillation of the 10 V / 5 V device at 100 rad/s with the
nonlinear electrostatic force, 0.2 um, 300 periods), same accuracy: every integrator's
end-state error is measured against one fine reference (the kernel at 3200 steps per
period, itself checked against DOP853 at rtol 1e-13), and solve_ivp's RK45 and DOP853 run at
the tolerance that gives the error of the kernel's 400 steps per period. Best of 3 wall
times each. Prints a JSON line with --json.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

from cberb_ros.model import OperatingPoint
from cberb_ros.model import _transient_kernel as kern
from cberb_ros.model.transient import LoopSettings, RateProfile, TransientModel, simulate

PERIODS = 300
STEPS_PER_PERIOD = 400  # the transient model's default (DEFAULT_STEPS_PER_PERIOD)
REFERENCE_STEPS = 3200  # RK4 error falls as h^4: 8x finer is ~4000x below the compared ones
REPEATS = 3
MATCH = 1.15  # accept a solve_ivp tolerance whose error is within this factor of RK4's


def _best_of(fn: Callable[[], object], repeats: int = REPEATS) -> tuple[float, object]:
    """(shortest wall time, last result) over ``repeats`` calls."""
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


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
    t_end = PERIODS * period

    def run_kernel(steps_per_period: int) -> np.ndarray:
        x = x0.copy()
        nsteps = PERIODS * steps_per_period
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
    rhs(0.0, x0)
    ref = run_kernel(REFERENCE_STEPS)
    scale = float(np.abs(ref).max())

    def error(x: np.ndarray) -> float:
        return float(np.abs(x - ref).max() / scale)

    def ivp(method: str, rtol: float) -> object:
        return solve_ivp(rhs, (0, t_end), x0, method=method, rtol=rtol, atol=rtol * scale)

    check = ivp("DOP853", 1e-13)
    t_kernel, xk = _best_of(lambda: run_kernel(STEPS_PER_PERIOD))
    assert isinstance(xk, np.ndarray)
    target = error(xk)

    def matched(method: str) -> dict[str, float | int]:
        """solve_ivp at the rtol whose end-state error is RK4's (secant in log-log)."""
        log_r, log_e = [], []
        rtol = 1e-9
        sol = None
        for _ in range(12):
            sol = ivp(method, rtol)
            err = error(sol.y[:, -1])  # type: ignore[attr-defined]
            if abs(math.log(err / target)) < math.log(MATCH):
                break
            log_r.append(math.log(rtol))
            log_e.append(math.log(err))
            # Error ~ rtol^p: p from the last two runs, 1 until there are two.
            p = 1.0
            if len(log_r) >= 2 and log_r[-1] != log_r[-2]:
                p = min(max((log_e[-1] - log_e[-2]) / (log_r[-1] - log_r[-2]), 0.3), 3.0)
            rtol = math.exp(log_r[-1] + (math.log(target) - log_e[-1]) / p)
        else:
            raise RuntimeError(f"{method}: no rtol matched the RK4 error {target:.3g}")
        wall, sol = _best_of(lambda: ivp(method, rtol))
        return {
            "rtol": rtol,
            "s": wall,
            "state_error": error(sol.y[:, -1]),  # type: ignore[attr-defined]
            "rhs_calls": int(sol.nfev),  # type: ignore[attr-defined]
        }

    rk45 = matched("RK45")
    dop853 = matched("DOP853")
    # The speed target: one simulated second of the device with both loops.
    t0 = time.perf_counter()
    res = simulate(op.with_bias(), RateProfile("constant", 100.0), 1.0, loops=LoopSettings(),
                   steps_per_period=STEPS_PER_PERIOD)  # fmt: skip
    t_second = time.perf_counter() - t0
    out = {
        "periods": PERIODS,
        "reference_steps_per_period": REFERENCE_STEPS,
        "reference_vs_dop853_1e-13": error(check.y[:, -1]),  # type: ignore[attr-defined]
        "kernel_steps_per_period": STEPS_PER_PERIOD,
        "kernel_s": t_kernel,
        "kernel_state_error": target,
        **{f"rk45_{k}": val for k, val in rk45.items()},
        **{f"dop853_{k}": val for k, val in dop853.items()},
        "speedup_vs_rk45": rk45["s"] / t_kernel,
        "speedup_vs_dop853": dop853["s"] / t_kernel,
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

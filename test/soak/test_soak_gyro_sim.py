"""gyro_sim as a console script under load: a long run at 1 kHz, a parameter storm, a command storm.

Each test has a short version (a few seconds, in ``make test``) and a long one (marked
``slow``, ``make soak``); both run the same code with a different duration.

Gaps are measured two ways. The *stamp* gap (header stamps of ``modal_frequencies``) is
what gyro_sim promises: a late tick back-fills the samples it owes on a regular grid, so
every step must be exactly one period (no sample missing, none repeated); that is asserted.
The *receive* gap (the probe's monotonic receipt times) also contains the scheduling of two
Python processes on a shared 2-core machine, so it is reported, and only bounded by gyro_sim's
own catch-up horizon (0.5 s: beyond it the grid restarts and samples are lost).
"""

from __future__ import annotations

import math
import random
import signal
import time
from dataclasses import dataclass, field
from typing import Any

import pytest

rclpy = pytest.importorskip("rclpy")

import _rosutil as ru  # noqa: E402
import psutil  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from cberb_ros.model import DeviceParameters, coupled_frequencies  # noqa: E402
from cberb_ros.sensor import build_operating_point  # noqa: E402

pytestmark = pytest.mark.ros

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
RSS_GROWTH_LIMIT_B = 5 * 1024 * 1024


def _durations(short: float, long: float, timeout_s: int) -> Any:
    return pytest.mark.parametrize(
        "duration_s",
        [
            pytest.param(short, id="short"),
            pytest.param(long, id="slow", marks=[pytest.mark.slow, pytest.mark.timeout(timeout_s)]),
        ],
    )


@dataclass
class Watch:
    """What the probe hears from one gyro_sim: frequency stamps, finiteness, diagnostics."""

    ns: str
    freq: ru.StampLog = field(default_factory=ru.StampLog)
    pairs: list[tuple[float, float, float]] = field(default_factory=list)
    keep_pairs: bool = False
    nonfinite: int = 0
    imu: int = 0
    imu_nonfinite: int = 0
    imu_x: list[float] = field(default_factory=list)
    diags: list[DiagnosticStatus] = field(default_factory=list)

    def on_freq(self, msg: Vector3Stamped) -> None:
        self.freq.add(msg)
        v = msg.vector
        if not ru.finite(v.x, v.y, v.z):
            self.nonfinite += 1
        if self.keep_pairs:
            self.pairs.append((v.x, v.y, v.z))

    def on_imu(self, msg: Imu) -> None:
        self.imu += 1
        a = msg.angular_velocity
        if not ru.finite(a.x, a.y, a.z, *msg.angular_velocity_covariance):
            self.imu_nonfinite += 1
        self.imu_x.append(a.x)

    def on_diag(self, msg: DiagnosticArray) -> None:
        self.diags.extend(ru.statuses(msg, f"{self.ns}/gyro_sim:"))

    def last_diag(self) -> dict[str, str]:
        assert self.diags, "no diagnostics from gyro_sim"
        return ru.diag_values(self.diags[-1])


def _watch(probe: ru.Probe, ns: str, *, imu: bool = False, keep_pairs: bool = False) -> Watch:
    w = Watch(ns, keep_pairs=keep_pairs)
    node = probe.node
    node.create_subscription(Vector3Stamped, f"{ns}/modal_frequencies", w.on_freq, RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", w.on_diag, 50)
    if imu:
        node.create_subscription(Imu, f"{ns}/imu/data_raw", w.on_imu, RELIABLE)
    return w


def _first_samples(probe: ru.Probe, sim: ru.Proc, w: Watch) -> None:
    ok = probe.spin_until(lambda: len(w.freq) > 0 or not sim.alive())
    assert ok and sim.alive(), f"no modal_frequencies from gyro_sim: {sim.tail()}"


def _assert_clean_exit(sim: ru.Proc) -> None:
    code, _ = sim.stop(signal.SIGINT)
    text = "\n".join(sim.lines)
    assert code == 0, f"gyro_sim exited {code}: {sim.tail(10)}"
    assert "Traceback" not in text, text


class Commander:
    """Publishes a spin_rate_cmd (x axis) now and every ``every_s`` until changed."""

    def __init__(self, probe: ru.Probe, ns: str, every_s: float = 0.05) -> None:
        self.pub = probe.node.create_publisher(Vector3Stamped, f"{ns}/spin_rate_cmd", 100)
        self.msg: Vector3Stamped | None = None
        probe.node.create_timer(every_s, self.republish)

    def matched(self) -> bool:
        return self.pub.get_subscription_count() > 0

    def send(self, x: float, y: float = 0.0) -> None:
        m = Vector3Stamped()
        m.vector.x, m.vector.y = x, y
        self.msg = m
        self.republish()

    def once(self, x: float, y: float = 0.0) -> None:
        """Publish one command without repeating it."""
        m = Vector3Stamped()
        m.vector.x, m.vector.y = x, y
        self.msg = None
        self.pub.publish(m)

    def republish(self) -> None:
        if self.msg is not None:
            self.pub.publish(self.msg)


# ---------------------------------------------------------------------------------------------
@pytest.mark.exclusive  # gaps at 1 kHz are measured: the run needs both cores
@_durations(short=5.0, long=600.0, timeout_s=1200)
def test_1khz_soak_memory_and_gaps(probe: ru.Probe, spawn: Any, duration_s: float) -> None:
    """1 kHz, sine profile, noise on: RSS growth after warm-up < 5 MB, stamps continuous."""
    period_ns = 1_000_000
    warmup_s = min(60.0, 0.4 * duration_s)
    ns = spawn.namespace()
    params = {
        "publish_rate": 1000.0,
        "profile": "sine",
        "profile_amplitude": 2.0,
        "profile_period": 1.0,
    }
    sim = spawn.node("gyro_sim", params, ns)
    w = _watch(probe, ns)
    _first_samples(probe, sim, w)
    proc = psutil.Process(sim.pid)
    probe.spin_for(warmup_s)
    rss0 = proc.memory_info().rss
    rss = [rss0]
    t0 = time.monotonic()
    while time.monotonic() - t0 < duration_s - warmup_s:
        probe.spin_for(1.0)
        assert sim.alive(), sim.tail()
        rss.append(proc.memory_info().rss)
    probe.spin_until(lambda: len(w.diags) > 0, 2.0)
    rep = w.freq.report(period_ns)
    diag = w.last_diag()
    growth = rss[-1] - rss0
    print(
        f"\n1 kHz soak {duration_s:.0f} s (warm-up {warmup_s:.0f} s): RSS {rss0 / 2**20:.2f} -> "
        f"{rss[-1] / 2**20:.2f} MiB (growth {growth / 2**20:+.3f} MiB, max "
        f"{(max(rss) - rss0) / 2**20:+.3f}); {rep.text()}; resyncs "
        f"{diag['sample_clock_resyncs']}; cpu {sum(proc.cpu_times()[:2]):.1f} s"
    )
    assert growth < RSS_GROWTH_LIMIT_B, f"RSS grew {growth / 2**20:.2f} MiB"
    rep.assert_continuous()
    span = (w.freq.stamps[-1] - w.freq.stamps[0]) // period_ns + 1
    assert span == len(w.freq), f"{len(w.freq)} samples for {span} grid points"
    assert len(w.freq) >= 0.5 * duration_s * 1000, "far fewer samples than 1 kHz"
    assert w.nonfinite == 0
    assert diag["sample_clock_resyncs"] == "0"
    _assert_clean_exit(sim)


# ---------------------------------------------------------------------------------------------
DEVICE = DeviceParameters()
STORM_RATE_RAD_S = 2.0
SENSES = (3.0, 4.0, 5.0, 6.0, 7.0)
DRIVES = (9.0, 10.0, 11.0)
# Invalid values and a word their refusal reason must contain.
BAD_VALUES: tuple[tuple[Any, str], ...] = (
    (math.nan, "finite"),
    (math.inf, "finite"),
    (-1.0, "negative"),
    (40.0, "pull-in"),
    (34.31, "pull-in"),
    (1e300, "pull-in"),
    ("high", "type"),
)


@dataclass(frozen=True)
class Op:
    mode_match: bool
    vdc_sense: float
    vdc_drive: float  # as configured; the applied one is matched under mode_match

    def applied(self) -> tuple[float, float, float, float]:
        """(vdc_sense, applied vdc_drive, lower Hz, upper Hz) at the storm's rate."""
        op = build_operating_point(
            DEVICE,
            vdc_drive=self.vdc_drive,
            vdc_sense=self.vdc_sense,
            mode_match=self.mode_match,
            quality_factor=1e4,
        )
        f = coupled_frequencies(op, STORM_RATE_RAD_S)
        return op.vdc_sense, op.vdc_drive, float(f.lower_hz), float(f.upper_hz)


def _next_request(rng: random.Random, cfg: Op) -> tuple[str, Any, str]:
    """(name, value, expectation): "ok" or a word of the refusal reason."""
    if rng.random() < 0.5:  # valid
        kind = rng.choice(("sense", "toggle") if cfg.mode_match else ("sense", "toggle", "drive"))
        if kind == "sense":
            return "vdc_sense", rng.choice([v for v in SENSES if v != cfg.vdc_sense]), "ok"
        if kind == "toggle":
            return "mode_match", not cfg.mode_match, "ok"
        return "vdc_drive", rng.choice([v for v in DRIVES if v != cfg.vdc_drive]), "ok"
    if cfg.mode_match and rng.random() < 0.2:  # a drive bias alone under mode_match
        return "vdc_drive", rng.choice([v for v in DRIVES if v != cfg.vdc_drive]), "mode_match"
    value, word = rng.choice(BAD_VALUES)
    name = "vdc_sense" if cfg.mode_match else rng.choice(("vdc_sense", "vdc_drive"))
    return name, value, word


@_durations(short=3.0, long=30.0, timeout_s=300)
def test_parameter_storm(probe: ru.Probe, spawn: Any, duration_s: float) -> None:
    """50 bias changes/s through set_parameters, valid and invalid mixed, noise off, 200 Hz."""
    period_ns = 5_000_000
    ns = spawn.namespace()
    sim = spawn.node("gyro_sim", {"noise": False, "publish_rate": 200.0}, ns)
    w = _watch(probe, ns, keep_pairs=True)
    cmd = Commander(probe, ns)
    client = probe.client(SetParameters, f"{ns}/gyro_sim/set_parameters")
    _first_samples(probe, sim, w)
    assert probe.spin_until(cmd.matched)
    cfg = Op(True, 5.0, 10.0)
    accepted = {cfg}
    start_pair = cfg.applied()[2:]
    cmd.send(STORM_RATE_RAD_S)
    assert probe.spin_until(lambda: bool(w.pairs) and w.pairs[-1][:2] == start_pair, 10.0), (
        f"gyro_sim never reached {STORM_RATE_RAD_S} rad/s: {w.pairs[-1:]}"
    )
    first = len(w.pairs) - 1
    d0 = len(w.diags)

    rng = random.Random(20240611)
    counts = {"ok": 0, "refused": 0}
    mismatches: list[str] = []
    t0 = time.monotonic()
    due = t0
    while time.monotonic() - t0 < duration_s:
        now = time.monotonic()
        if now < due:
            probe.executor.spin_once(timeout_sec=due - now)
            continue
        due += 0.02  # 50 changes per second; late ones go out back to back
        name, value, expect = _next_request(rng, cfg)
        (result,) = probe.set_params(client, {name: value})
        if expect == "ok":
            if not result.successful:
                mismatches.append(f"{name}={value!r} refused: {result.reason}")
                continue
            counts["ok"] += 1
            if name == "mode_match":
                cfg = Op(value, cfg.vdc_sense, cfg.vdc_drive)
            elif name == "vdc_sense":
                cfg = Op(cfg.mode_match, value, cfg.vdc_drive)
            else:
                cfg = Op(cfg.mode_match, cfg.vdc_sense, value)
            accepted.add(cfg)
        else:
            counts["refused"] += 1
            if result.successful:
                mismatches.append(f"{name}={value!r} accepted (expected {expect!r})")
            elif not result.reason.strip() or expect not in result.reason:
                mismatches.append(f"{name}={value!r}: reason {result.reason!r} lacks {expect!r}")
    elapsed = time.monotonic() - t0
    probe.spin_until(lambda: len(w.diags) > d0 + 1, 3.0)
    rep = w.freq.report(period_ns, start=first)
    assert not mismatches, mismatches[:5]

    # Every sample and every diagnostics report is at an operating point that was accepted.
    ops = {op.applied() for op in accepted}
    pairs = [(lo, hi) for _, _, lo, hi in ops]
    unmatched = [
        p
        for p in w.pairs[first:]
        if not any(abs(p[0] - lo) < 1e-6 and abs(p[1] - hi) < 1e-6 for lo, hi in pairs)
    ]
    biases = {(vs, vd) for vs, vd, _, _ in ops}
    bad_diag = []
    for s in w.diags[d0:]:
        v = ru.diag_values(s)
        b = (float(v["vdc_sense_v"]), float(v["vdc_drive_v"]))
        if not any(
            math.isclose(b[0], vs, rel_tol=1e-8) and math.isclose(b[1], vd, rel_tol=1e-8)
            for vs, vd in biases
        ):
            bad_diag.append(b)
    seen = {
        i
        for i, (lo, hi) in enumerate(pairs)
        if any(abs(p[0] - lo) < 1e-6 and abs(p[1] - hi) < 1e-6 for p in w.pairs[first:])
    }
    print(
        f"\nparameter storm {duration_s:.0f} s: {counts['ok']} accepted, {counts['refused']} "
        f"refused ({(counts['ok'] + counts['refused']) / elapsed:.1f} requests/s); "
        f"{len(accepted)} operating points accepted, {len(seen)} seen in the output; "
        f"{len(w.diags) - d0} diagnostics; {rep.text()}"
    )
    # The expected pairs of distinct points must be far apart for the membership to mean much.
    assert (
        min(max(abs(a[0] - b[0]), abs(a[1] - b[1])) for a in pairs for b in pairs if a != b) > 1e-3
    )
    assert not unmatched, f"{len(unmatched)} samples at no accepted point, e.g. {unmatched[:3]}"
    assert not bad_diag, f"diagnostics at biases never accepted: {bad_diag[:3]}"
    assert len(w.diags) > d0, "no diagnostics during the storm"
    assert counts["refused"] > 0 and counts["ok"] > 0
    assert (counts["ok"] + counts["refused"]) / elapsed >= 25.0, "storm far below 50 changes/s"
    rep.assert_continuous()
    assert w.nonfinite == 0
    _assert_clean_exit(sim)


# ---------------------------------------------------------------------------------------------
FINITE_STORM = (
    2.0,
    -2.0,
    1e300,
    -1e300,
    1e6,
    -1e6,
    1.7976931348623157e308,
    5e-324,
    -0.0,
    1e-300,
    9.2e4,
    -9.2e4,
    0.0,
)
NONFINITE_STORM = (math.nan, math.inf, -math.inf)


@_durations(short=3.0, long=30.0, timeout_s=300)
def test_command_storm(probe: ru.Probe, spawn: Any, duration_s: float) -> None:
    """NaN, inf, huge and alternating commands at 500/s; outputs finite; recovery after."""
    period_ns = 5_000_000
    ns = spawn.namespace()
    sim = spawn.node("gyro_sim", {"publish_rate": 200.0}, ns)  # noise on
    w = _watch(probe, ns, imu=True)
    cmd = Commander(probe, ns)
    _first_samples(probe, sim, w)
    assert probe.spin_until(cmd.matched)
    first = len(w.freq)
    d0 = len(w.diags)

    rng = random.Random(7)
    sent = {"finite": 0, "nonfinite": 0}
    t0 = time.monotonic()
    due = t0
    k = 0
    while time.monotonic() - t0 < duration_s:
        now = time.monotonic()
        if now < due:
            probe.executor.spin_once(timeout_sec=due - now)
            continue
        due += 0.002
        k += 1
        if k % 2:  # rapidly alternating extremes on every other command
            value = (1e6 if (k // 2) % 2 else -1e6) * rng.choice((1.0, 1e-12, 1e294))
        elif rng.random() < 0.4:
            value = rng.choice(NONFINITE_STORM)
        else:
            value = rng.choice(FINITE_STORM)
        sent["finite" if math.isfinite(value) else "nonfinite"] += 1
        cmd.once(value, y=math.nan if k % 7 == 0 else 0.0)  # NaN off-axis is not dropped
    storm_diags = w.diags[d0:]

    # Recovery: a valid command is reflected within the deadline.
    i0 = len(w.imu_x)
    t_cmd = time.monotonic()
    cmd.send(STORM_RATE_RAD_S)

    def settled() -> bool:
        tail = w.imu_x[i0:][-10:]
        return len(tail) == 10 and all(abs(x - STORM_RATE_RAD_S) < 0.02 for x in tail)

    assert probe.spin_until(settled, 5.0), f"no recovery: {w.imu_x[-5:]}"
    recovery_s = time.monotonic() - t_cmd
    d1 = len(w.diags)

    def ok_again() -> bool:
        return any(s.level == DiagnosticStatus.OK for s in w.diags[d1 + 1 :])

    assert probe.spin_until(ok_again, 5.0), [s.message for s in w.diags[d1:]]
    rep = w.freq.report(period_ns, start=first)
    totals = w.last_diag()
    dropped = int(totals["dropped_commands_total"])
    clamped = int(totals["clamped_samples_total"])
    print(
        f"\ncommand storm {duration_s:.0f} s: sent {sent['finite']} finite, "
        f"{sent['nonfinite']} non-finite; diagnostics: {dropped} dropped, {clamped} clamped "
        f"samples, invalid estimates {totals['invalid_estimates_total']}, levels "
        f"{sorted({int.from_bytes(s.level, 'little') for s in storm_diags})}; "
        f"recovered in {recovery_s:.3f} s; {w.imu} imu ({w.imu_nonfinite} non-finite); "
        f"{rep.text()}"
    )
    assert w.nonfinite == 0 and w.imu_nonfinite == 0, (w.nonfinite, w.imu_nonfinite)
    assert 0 < dropped <= sent["nonfinite"], (dropped, sent)
    assert clamped > 0
    assert any(s.level == DiagnosticStatus.ERROR and "clamped" in s.message for s in storm_diags), [
        s.message for s in storm_diags
    ]
    assert any("dropped" in s.message for s in storm_diags), [s.message for s in storm_diags]
    rep.assert_continuous()
    _assert_clean_exit(sim)


# ---------------------------------------------------------------------------------------------
# Settings inside the declared ranges that used to kill gyro_sim from a parameter callback or
# its next tick: a publish rate whose timer period (int64 ns) overflows, a profile period so
# short that t / period overflows (sin(inf) raises, inf % 1 is NaN), an offset and an
# amplitude whose sum overflows. Each is refused with a reason, or the output stays finite.
EXTREME_SETTINGS: tuple[dict[str, Any], ...] = (
    {"publish_rate": 1e-123},
    {"publish_rate": 5e-324},
    {"profile": "sine", "profile_period": 5e-324},
    {"profile": "ramp", "profile_period": 1e-310},
    {"profile": "step", "profile_period": 1e-320},
    {"profile": "constant", "profile_amplitude": 1e308, "profile_offset": 1e308},
    {"profile": "sine", "profile_amplitude": -1.7e308, "profile_offset": -1.7e308},
)


def test_extreme_settings_never_stop_the_output(probe: ru.Probe, spawn: Any) -> None:
    period_ns = 5_000_000
    ns = spawn.namespace()
    sim = spawn.node("gyro_sim", {"noise": False, "profile": "sine"}, ns)
    w = _watch(probe, ns)
    client = probe.client(SetParameters, f"{ns}/gyro_sim/set_parameters")
    _first_samples(probe, sim, w)
    defaults = {
        "publish_rate": 200.0,
        "profile": "sine",
        "profile_period": 10.0,
        "profile_amplitude": 1.0,
        "profile_offset": 0.0,
    }
    outcome = []
    for params in EXTREME_SETTINGS:
        results = probe.set_params(client, {**defaults, **params})
        refused = [r.reason for r in results if not r.successful]
        assert all(reason.strip() for reason in refused), results
        n = len(w.freq)
        assert probe.spin_until(lambda n=n: len(w.freq) > n + 40 or not sim.alive(), 10.0)
        assert sim.alive(), f"gyro_sim died after {params}: {sim.tail(8)}"
        outcome.append("refused" if refused else "accepted")
    print(f"\nextreme settings: {outcome}")
    assert w.nonfinite == 0
    w.freq.report(period_ns).assert_continuous()
    _assert_clean_exit(sim)

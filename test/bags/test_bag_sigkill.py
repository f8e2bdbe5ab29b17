"""A recording killed with SIGKILL mid-write: recover and repair what was flushed.

The child records continuously and reports ``written flushed`` after every batch on
stdout: ``written`` counts messages handed to the writer, ``flushed`` those whose chunk
was complete in the file (``BagWriter.flushed_message_count``). After SIGKILL the
parent asserts, from the last report, that

* every message reported flushed is recovered (``recovered >= flushed``),
* nothing is invented (``recovered <= written + batch``: at most one unreported batch),
* the loss is only the pending chunk: ``recovered >= 99 %`` of ``written``. A writer
  that buffered in memory, or used 1 MiB chunks, fails this at 200 000 messages,
* recovered messages are exactly messages 0..R-1 with their values.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

import cberb_ros
from cberb_ros.bags import BagReader, decode_vector3_stamped, repair_bag

BATCH = 100
T0_NS = 1_700_000_000_000_000_000
CHILD = textwrap.dedent(
    f"""
    import sys
    import numpy as np
    from cberb_ros.bags import VECTOR3_STAMPED, BagWriter, encode_vector3_stamped

    bag = BagWriter(sys.argv[1])
    bag.add_topic("/gyro/rate", VECTOR3_STAMPED)
    bag.set_custom_data("operating_point", '{{"vdc_drive": 10.0}}')
    i = 0
    while True:
        idx = np.arange(i, i + {BATCH})
        stamp_ns = {T0_NS} + idx * 1_000_000
        xyz = np.column_stack([idx, -idx, 0.5 * idx]).astype(float)
        bag.write_many("/gyro/rate", stamp_ns, encode_vector3_stamped(stamp_ns, "gyro", xyz))
        i += {BATCH}
        sys.stdout.write(f"{{i}} {{bag.flushed_message_count}}\\n")
        sys.stdout.flush()
    """
)


def _record_and_kill(bag: Path, kill_after: int) -> tuple[int, int]:
    env = dict(os.environ)
    root = str(Path(cberb_ros.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(bag)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            if int(line.split()[0]) >= kill_after:
                break
        else:
            pytest.fail(
                f"recorder exited early: {proc.stderr.read().decode() if proc.stderr else ''}"
            )
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        rest = proc.stdout.read().decode()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    lines = [line.decode(), *rest.splitlines()]
    reports = [r.split() for r in lines if r.strip()]
    written, flushed = (int(x) for x in [r for r in reports if len(r) == 2][-1])
    return written, flushed


@pytest.mark.parametrize("kill_after", [200_000, 263_417])
def test_sigkill_mid_recording(tmp_path: Path, kill_after: int) -> None:
    bag = tmp_path / "killed"
    written, flushed = _record_and_kill(bag, kill_after)
    assert written >= kill_after and flushed > 0

    with BagReader(bag) as reader:  # the killed bag is readable as it is
        assert reader.truncated
        recovered = reader.recovered_message_count
    assert flushed <= recovered <= written + BATCH
    assert recovered >= 0.99 * written, (recovered, written)

    report = repair_bag(bag)
    assert dict(report.messages_per_topic) == {"/gyro/rate": recovered}
    assert (bag / "killed_0.mcap.damaged").exists()

    with Reader(bag) as reader:
        assert reader.message_count == recovered
        assert reader.storage.metadata.custom == {"operating_point": '{"vdc_drive": 10.0}'}
    with BagReader(bag) as reader:
        assert not reader.truncated
        raw = reader.read_messages()["/gyro/rate"]
    batch = decode_vector3_stamped(raw.payloads)
    idx = np.arange(recovered)
    np.testing.assert_array_equal(batch.stamp_ns, T0_NS + idx * 1_000_000)
    np.testing.assert_array_equal(batch.xyz, np.column_stack([idx, -idx, 0.5 * idx]))
    np.testing.assert_array_equal(raw.log_time_ns, batch.stamp_ns)

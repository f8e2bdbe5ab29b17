"""Write with BagWriter, read back through rosbags, the mcap package and BagReader."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from cberb_ros.bags import (
    IMU,
    RELIABLE_QOS,
    SENSOR_DATA_QOS,
    VECTOR3_STAMPED,
    BagError,
    BagReader,
    BagWriter,
    QosProfile,
    decode_imu,
    decode_vector3_stamped,
    encode_imu,
    encode_vector3_stamped,
    read_bag,
    split_rows,
)

T0_NS = 1_700_000_000_000_000_000
N_RATE = 5_000
N_IMU = 1_200
OPERATING_POINT = json.dumps({"vdc_drive": 10.0, "vdc_sense": 5.0, "lower_hz": 1234.5})


def _imu_parts(n: int, rng: np.random.Generator) -> list[np.ndarray]:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return [
        q,
        rng.random((n, 9)),
        rng.normal(size=(n, 3)),
        rng.random((n, 9)),
        rng.normal(size=(n, 3)),
        rng.random((n, 9)),
    ]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """A bag with a bulk-written Vector3Stamped topic and an Imu topic written one by one."""
    rng = np.random.default_rng(7)
    rate_t = T0_NS + np.arange(N_RATE, dtype=np.int64) * 1_000_000
    xyz = rng.normal(size=(N_RATE, 3))
    imu_t = T0_NS + 500_000 + np.arange(N_IMU, dtype=np.int64) * 4_000_000
    imu = _imu_parts(N_IMU, rng)
    path = tmp_path_factory.mktemp("bags") / "run1"
    sensor_qos = QosProfile(depth=5, reliability="best_effort", deadline_ns=2_000_000)
    with BagWriter(path, chunk_size_bytes=8 * 1024) as bag:
        bag.add_topic("/gyro/rate", VECTOR3_STAMPED, qos=[sensor_qos])
        bag.add_topic("/imu/data_raw", IMU, qos=[SENSOR_DATA_QOS, RELIABLE_QOS])
        bag.set_custom_data("operating_point", OPERATING_POINT)
        encoded_imu = split_rows(encode_imu(imu_t, "imu_link", *imu))
        payloads = encode_vector3_stamped(rate_t, "gyro_link", xyz)
        for k in range(0, N_RATE, 1000):  # interleave bulk and single writes in time
            bag.write_many("/gyro/rate", rate_t[k : k + 1000], payloads[k : k + 1000])
            for i in np.flatnonzero((imu_t >= rate_t[k]) & (imu_t < rate_t[k] + 10**9)):
                bag.write("/imu/data_raw", int(imu_t[i]), encoded_imu[i])
        assert bag.message_count == N_RATE + N_IMU
    return {
        "path": path,
        "rate_t": rate_t,
        "xyz": xyz,
        "imu_t": imu_t,
        "imu": imu,
        "qos": sensor_qos,
    }


def test_bag_layout_and_metadata(recorded: dict) -> None:
    path: Path = recorded["path"]
    assert sorted(p.name for p in path.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run1_0.mcap"]
    assert info["message_count"] == N_RATE + N_IMU
    assert info["starting_time"]["nanoseconds_since_epoch"] == T0_NS
    end = max(recorded["rate_t"][-1], recorded["imu_t"][-1])
    assert info["duration"]["nanoseconds"] == end - T0_NS
    assert info["custom_data"] == {"operating_point": OPERATING_POINT}
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert topics["/gyro/rate"]["message_count"] == N_RATE
    qos = topics["/gyro/rate"]["topic_metadata"]["offered_qos_profiles"]
    assert qos[0]["reliability"] == "best_effort"
    assert qos[0]["deadline"] == {"sec": 0, "nsec": 2_000_000}
    assert qos[0]["lifespan"] == {"sec": 9223372036, "nsec": 854775807}
    imu_hash = get_typestore(Stores.ROS2_KILTED).hash_rihs01(IMU)
    assert topics["/imu/data_raw"]["topic_metadata"]["type_description_hash"] == imu_hash


def test_rosbags_reader_sees_everything(recorded: dict) -> None:
    path: Path = recorded["path"]
    with Reader(path) as reader:
        assert reader.message_count == N_RATE + N_IMU
        assert reader.topics["/gyro/rate"].msgtype == VECTOR3_STAMPED
        assert reader.topics["/imu/data_raw"].msgcount == N_IMU
        assert reader.storage.metadata.custom == {"operating_point": OPERATING_POINT}
        qos = reader.topics["/imu/data_raw"].connections[0].ext.offered_qos_profiles
        assert [q.reliability.name for q in qos] == ["BEST_EFFORT", "RELIABLE"]
        assert [q.depth for q in qos] == [5, 10]
        times = [t for _, t, _ in reader.messages()]
    assert times == sorted(times)
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == "/gyro/rate"]
        got = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(conns)]
    assert [t for t, _ in got] == recorded["rate_t"].tolist()
    xyz = np.array([[m.vector.x, m.vector.y, m.vector.z] for _, m in got])
    np.testing.assert_array_equal(xyz, recorded["xyz"])
    assert {m.header.frame_id for _, m in got} == {"gyro_link"}


def test_mcap_reader_decodes_same_values(recorded: dict) -> None:
    mcap_file = recorded["path"] / "run1_0.mcap"
    with mcap_file.open("rb") as f:
        # Every chunk CRC and the summary must check out.
        records = list(StreamReader(f, validate_crcs=True).records)
    assert type(records[-1]).__name__ == "Footer"
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == N_RATE + N_IMU
        assert len(summary.chunk_indexes) > 10  # small chunks, not one big buffer
        imu = [
            (m.log_time, d) for _, _, m, d in reader.iter_decoded_messages(topics=["/imu/data_raw"])
        ]
    assert [t for t, _ in imu] == recorded["imu_t"].tolist()
    w = np.array(
        [[d.angular_velocity.x, d.angular_velocity.y, d.angular_velocity.z] for _, d in imu]
    )
    np.testing.assert_array_equal(w, recorded["imu"][2])
    cov = np.array([d.linear_acceleration_covariance for _, d in imu])
    np.testing.assert_array_equal(cov, recorded["imu"][5])
    stamps = [d.header.stamp.sec * 10**9 + d.header.stamp.nanosec for _, d in imu]
    assert stamps == recorded["imu_t"].tolist()


def test_bag_reader_bulk_decode(recorded: dict) -> None:
    with BagReader(recorded["path"]) as reader:
        assert not reader.truncated
        assert {n: t.message_count for n, t in reader.topics.items()} == {
            "/gyro/rate": N_RATE,
            "/imu/data_raw": N_IMU,
        }
        assert reader.topics["/gyro/rate"].offered_qos_profiles == (recorded["qos"],)
        assert reader.topics["/imu/data_raw"].offered_qos_profiles == (
            SENSOR_DATA_QOS,
            RELIABLE_QOS,
        )
        assert json.loads(reader.read_custom_data()["operating_point"])["vdc_drive"] == 10.0
        raw = reader.read_messages()
    rate = decode_vector3_stamped(raw["/gyro/rate"].payloads)
    np.testing.assert_array_equal(raw["/gyro/rate"].log_time_ns, recorded["rate_t"])
    np.testing.assert_array_equal(rate.stamp_ns, recorded["rate_t"])
    np.testing.assert_array_equal(rate.xyz, recorded["xyz"])
    assert rate.frame_id == "gyro_link"
    imu = decode_imu(raw["/imu/data_raw"].payloads)
    assert raw["/imu/data_raw"].msgtype == IMU
    np.testing.assert_array_equal(imu.stamp_ns, recorded["imu_t"])
    np.testing.assert_array_equal(imu.orientation_xyzw, recorded["imu"][0])
    np.testing.assert_array_equal(imu.linear_acceleration_m_s2, recorded["imu"][4])


def test_bare_mcap_file_reads_the_same(recorded: dict) -> None:
    mcap_file = recorded["path"] / "run1_0.mcap"
    with BagReader(mcap_file) as reader:
        assert reader.files == (mcap_file,)
        assert reader.topics["/gyro/rate"].message_count == N_RATE
        # custom_data also travels inside the MCAP (rosbag2 serialized_metadata record)
        assert reader.read_custom_data() == {"operating_point": OPERATING_POINT}
        raw = reader.read_messages(["/gyro/rate"])
    np.testing.assert_array_equal(
        decode_vector3_stamped(raw["/gyro/rate"].payloads).xyz, recorded["xyz"]
    )


def test_reads_bag_written_by_rosbags(tmp_path: Path) -> None:
    store = get_typestore(Stores.ROS2_KILTED)
    t = T0_NS + np.arange(3000, dtype=np.int64) * 777
    xyz = np.random.default_rng(3).normal(size=(3000, 3))
    with Writer(tmp_path / "rb", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/v", VECTOR3_STAMPED, typestore=store)
        for ti, row in zip(
            t.tolist(), split_rows(encode_vector3_stamped(t, "odom", xyz)), strict=True
        ):
            w.write(conn, ti, row)
        w.set_custom_data("k", "v")
    raw = read_bag(tmp_path / "rb")["/v"]
    np.testing.assert_array_equal(raw.log_time_ns, t)
    np.testing.assert_array_equal(decode_vector3_stamped(raw.payloads).xyz, xyz)
    assert BagReader(tmp_path / "rb").read_custom_data() == {"k": "v"}


def test_unsorted_writes_come_back_in_time_order(tmp_path: Path) -> None:
    t = np.array([5, 3, 9, 1, 7], dtype=np.int64) * 10**9
    xyz = np.arange(15.0).reshape(5, 3)
    with BagWriter(tmp_path / "b") as bag:
        bag.add_topic("/v", VECTOR3_STAMPED)
        bag.write_many("/v", t, encode_vector3_stamped(t, "f", xyz))
    raw = read_bag(tmp_path / "b")["/v"]
    order = np.argsort(t)
    np.testing.assert_array_equal(raw.log_time_ns, t[order])
    np.testing.assert_array_equal(decode_vector3_stamped(raw.payloads).xyz, xyz[order])
    with Reader(tmp_path / "b") as reader:
        assert [ts for _, ts, _ in reader.messages()] == sorted(t.tolist())


def test_variable_length_payloads(tmp_path: Path) -> None:
    """A topic whose messages differ in length takes the per-message record path."""
    t = np.arange(50, dtype=np.int64) * 10**6
    payloads = [bytes([i]) * (i + 1) for i in range(50)]
    with BagWriter(tmp_path / "b", chunk_size_bytes=256) as bag:
        bag.add_topic("/blob", "std_msgs/msg/String")
        bag.write_many("/blob", t, payloads)
    raw = read_bag(tmp_path / "b")["/blob"]
    assert raw.payloads == payloads
    with Reader(tmp_path / "b") as reader:
        assert [bytes(d) for _, _, d in reader.messages()] == payloads


def test_writer_lifecycle_and_errors(tmp_path: Path) -> None:
    path = tmp_path / "b"
    bag = BagWriter(path)
    # metadata.yaml exists from the start, with zero counts.
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 0
    bag.add_topic("/v", VECTOR3_STAMPED)
    with pytest.raises(BagError, match="added twice"):
        bag.add_topic("/v", VECTOR3_STAMPED)
    with pytest.raises(BagError, match="unknown to the typestore"):
        bag.add_topic("/x", "no_pkg/msg/Nothing")
    with pytest.raises(BagError, match="not added"):
        bag.write("/w", 0, b"")
    with pytest.raises(BagError, match="negative"):
        bag.write_many("/v", np.array([-1]), [b"\x00" * 44])
    with pytest.raises(BagError, match="does not match"):
        bag.write_many("/v", np.array([1, 2]), [b"\x00" * 44])
    bag.finish()
    bag.finish()  # safe twice
    with pytest.raises(BagError, match="already finished"):
        bag.write("/v", 1, b"")
    with pytest.raises(BagError, match="exists already"):
        BagWriter(path)
    assert read_bag(path)["/v"].payloads == []


def test_context_manager_finishes_after_an_error(tmp_path: Path) -> None:
    t = np.arange(10, dtype=np.int64)
    with pytest.raises(RuntimeError), BagWriter(tmp_path / "b") as bag:
        bag.add_topic("/v", VECTOR3_STAMPED)
        bag.write_many("/v", t, encode_vector3_stamped(t, "f", np.zeros((10, 3))))
        raise RuntimeError("simulated failure")
    with Reader(tmp_path / "b") as reader:
        assert reader.message_count == 10

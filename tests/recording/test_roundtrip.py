"""Record real MCAP files through the recorder and read them back."""
import numpy as np
import pytest

from cosim.errors import InputError, LogError
from cosim.master import Execution, System
from cosim.recording.reader import read_log
from cosim.recording.recorder import Recorder
from tests.master.fakes import Gain, Integrator


def run_recorded(path, duration_ns=200_000_000, plant_step=500_000, **kw):
    plant, ctrl = Integrator(step_ns=plant_step), Gain(step_ns=1_000_000)
    system = System([plant, ctrl], ["plant.x -> controller.x", "controller.u -> plant.u"])
    rec = Recorder(path, metadata={"scenario": {"goal": [0.0, -0.25, -0.7]}}, attachments=[
        ("scenario.toml", "application/toml", b"goal = [0.0, -0.25, -0.7]\n")], **kw)
    result = Execution(system, [rec]).run(duration_ns)
    return result, plant


def test_every_signal_comes_back_exactly_at_its_own_rate(tmp_path):
    path = tmp_path / "run.mcap"
    result, plant = run_recorded(path)
    log = read_log(path)
    assert not log.truncated and log.problems == []
    x = log["plant"]
    assert x.ports == ["x"] and x.units == ["m"]
    # plant at 0.5 ms, controller at 1 ms, both including the final point at 0.2 s
    assert len(x) == 401 and len(log["controller"]) == 201
    np.testing.assert_array_equal(np.diff(x.t_ns), 500_000)
    expected = (1 - 5e-3) ** (np.arange(401) // 2) * np.where(np.arange(401) % 2, 1 - 2.5e-3, 1.0)
    np.testing.assert_allclose(x["x"], expected, rtol=1e-12)
    np.testing.assert_allclose(log["controller"]["u"], -5.0 * x["x"][::2], rtol=1e-15)
    assert log.json_metadata("scenario")["goal"] == [0.0, -0.25, -0.7]
    assert log.attachments["scenario.toml"].startswith(b"goal")
    assert any("run ended" in e.message for e in log.events)
    assert log.metadata["result"]["stop_reason"] == "completed"


def test_messages_decode_with_an_independent_ros2_decoder(tmp_path):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders
    from mcap_ros2.decoder import DecoderFactory as Ros2Decoders
    path = tmp_path / "run.mcap"
    run_recorded(path, duration_ns=20_000_000)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[Ros2Decoders(), ProtobufDecoders()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 0
        schemas = {s.name for s in summary.schemas.values()}
        assert {"quattro_cosim/msg/Plant", "quattro_cosim/msg/Controller", "foxglove.Log"} <= schemas
        xs = [m.x for _, _, _, m in reader.iter_decoded_messages(topics=["/plant"])]
    assert len(xs) == 41 and xs[0] == 1.0


def test_a_log_cut_mid_chunk_reads_what_was_flushed(tmp_path):
    path = tmp_path / "run.mcap"
    run_recorded(path, duration_ns=3_000_000_000, flush_every_s=0.5)
    whole = read_log(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    log = read_log(cut)
    assert log.truncated and log.problems
    n = len(log["plant"])
    assert 0 < n < len(whole["plant"])
    np.testing.assert_array_equal(log["plant"].values, whole["plant"].values[:n])


def test_foreign_and_missing_files_are_clear_errors(tmp_path):
    from mcap.writer import Writer
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/imu", "json", sid)
        w.add_message(cid, 0, b"{}", 0)
        w.finish()
    with pytest.raises(LogError, match="not a quattro-cosim log.*topics: /imu"):
        read_log(other)
    with pytest.raises(LogError, match="does not exist"):
        read_log(tmp_path / "nope.mcap")
    text = tmp_path / "notes.mcap"
    text.write_text("hello")
    with pytest.raises(LogError, match="not an MCAP file"):
        read_log(text)


def test_unwritable_output_path_is_input_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(InputError, match="cannot write the log"):
        Recorder(blocker / "run.mcap")


def test_a_fault_leaves_a_valid_log_with_the_fault_recorded(tmp_path):
    path = tmp_path / "fault.mcap"
    plant, ctrl = Integrator(), Gain(fail_at_ns=50_000_000)
    system = System([plant, ctrl], ["plant.x -> controller.x", "controller.u -> plant.u"])
    result = Execution(system, [Recorder(path)]).run(200_000_000)
    assert result.faulted
    log = read_log(path)
    assert not log.truncated
    assert log["plant"].t_ns[-1] == 50_000_000
    errors = [e for e in log.events if e.level == "error"]
    assert errors and "failed on purpose" in errors[0].message and errors[0].t_ns == 50_000_000


def _library_rows(path, topic):
    """Every message of a topic as decoded by the mcap package alone: (times, rows)."""
    from mcap.reader import make_reader
    times, rows = [], []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=[topic]):
            times.append(message.log_time)
            rows.append(np.frombuffer(message.data[4:], dtype="<f8"))
    return np.array(times), np.array(rows)


def test_fast_chunk_split_equals_the_mcap_package(tmp_path):
    path = tmp_path / "run.mcap"
    run_recorded(path, duration_ns=2_000_000_000, chunk_size=64 * 1024)
    log = read_log(path)
    for name in ("plant", "controller"):
        t, rows = _library_rows(path, f"/{name}")
        np.testing.assert_array_equal(log[name].t_ns, t)
        np.testing.assert_array_equal(log[name].values, rows)


def test_a_chunk_whose_index_was_cut_off_is_still_read(tmp_path):
    from mcap.reader import make_reader
    path = tmp_path / "run.mcap"
    run_recorded(path, duration_ns=2_000_000_000, chunk_size=32 * 1024)
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) > 3
    second = chunks[1]
    cut = tmp_path / "cut.mcap"
    # end the file right after the second chunk, before the message indexes that follow it
    cut.write_bytes(path.read_bytes()[: second.chunk_start_offset + second.chunk_length])
    log, whole = read_log(cut), read_log(path)
    assert log.truncated
    n = len(log["plant"])
    assert n > 0 and log["plant"].t_ns[-1] >= second.message_end_time - 500_000
    np.testing.assert_array_equal(log["plant"].values, whole["plant"].values[:n])


def test_a_chunk_cut_among_its_message_indexes_keeps_every_channel(tmp_path):
    """Channels whose index after the chunk was cut off are found by parsing the chunk."""
    from mcap.reader import make_reader
    from mcap.records import MessageIndex
    from mcap.stream_reader import StreamReader
    path = tmp_path / "run.mcap"
    run_recorded(path, duration_ns=2_000_000_000, chunk_size=32 * 1024)
    with open(path, "rb") as f:
        second = make_reader(f).get_summary().chunk_indexes[1]
    end_of_chunk = second.chunk_start_offset + second.chunk_length
    with open(path, "rb") as f:       # the first message index after the second chunk
        f.seek(end_of_chunk)
        first_index = next(StreamReader(f, skip_magic=True).records)
        cut_at = f.tell()
    assert isinstance(first_index, MessageIndex)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:cut_at])
    log, whole = read_log(cut), read_log(path)
    assert log.truncated and log.damaged_at == cut_at
    for name in ("plant", "controller"):
        n = len(log[name])
        # both channels reach the second chunk's last messages (the controller's every 1 ms)
        assert log[name].t_ns[-1] >= second.message_end_time - 1_000_000
        np.testing.assert_array_equal(log[name].values, whole[name].values[:n])


@pytest.mark.parametrize("writer", ["inline", "process"])
def test_channels_of_other_observers_go_out_in_time_order_with_the_signals(tmp_path, writer):
    """add_channel before the run (the channel opens with the log) and during it; write() messages of any size
    reach the file in time order with the recorded signals."""
    from mcap.reader import make_reader
    from cosim.master.execution import Observer
    path = tmp_path / "extra.mcap"
    plant, ctrl = Integrator(step_ns=500_000), Gain(step_ns=1_000_000)
    system = System([plant, ctrl], ["plant.x -> controller.x", "controller.u -> plant.u"])
    rec = Recorder(path, writer=writer)
    early = rec.add_channel("/extra/early", "test.Blob", "", b"", "application/octet-stream")

    class Writer(Observer):
        sample_every_ns = 10_000_000

        def start(self, system, t_ns):
            self.late = rec.add_channel("/extra/late", "test.Blob", "", b"", "application/octet-stream",
                                        {"what": "late"})

        def sample(self, t_ns, phase):
            rec.write(early, t_ns, bytes(range(t_ns // 10_000_000 % 200)))     # sizes 0, 1, 2, ...
            rec.write(self.late, t_ns, b"x")

    Execution(system, [Writer(), rec]).run(100_000_000)
    with open(path, "rb") as f:
        reader = make_reader(f)
        seen = [(channel.topic, message.log_time, message.data) for _, channel, message in
                reader.iter_messages(log_time_order=False)]
    early_msgs = [(t, d) for topic, t, d in seen if topic == "/extra/early"]
    assert [t for t, _ in early_msgs] == list(range(0, 100_000_001, 10_000_000))
    assert all(len(d) == k for k, (_, d) in enumerate(early_msgs))
    assert len([1 for topic, _, _ in seen if topic == "/extra/late"]) == 11
    times = [t for _, t, _ in seen]
    assert times == sorted(times)            # one time order in the file, signals and extra channels together
    assert not read_log(path).problems


@pytest.mark.parametrize("first_k", [0, 1, 4, 5])
def test_blocks_of_exchanges_record_what_one_exchange_at_a_time_does(tmp_path, first_k):
    """sample_block (the compiled engine's blocks, of any length, from any phase) keeps the rows of each
    channel's own phases, as sample does exchange by exchange."""
    plant, ctrl = Integrator(step_ns=500_000), Gain(step_ns=1_000_000)
    slow = Gain(name="slow", step_ns=1_500_000)
    system = System([plant, ctrl, slow], ["plant.x -> controller.x", "controller.u -> plant.u",
                                          "plant.x -> slow.x"])
    H = system.hyperperiod
    assert H == 6 and sorted(s.stride for s in system.slots.values()) == [1, 2, 3]
    rng = np.random.default_rng(first_k)
    n = 400
    ks = np.arange(first_k, first_k + n)
    rows = rng.standard_normal((n, len(system.outputs)))
    logs = {}
    for how in ("one", "blocks"):
        path = tmp_path / f"{how}.mcap"
        rec = Recorder(path, writer="inline", batch_s=0.01)
        rec.start(system, 0)
        rec._k = first_k                     # as after first_k exchanges
        if how == "one":
            for k, row in zip(ks.tolist(), rows):
                system.outputs[:] = row
                rec.sample(k * system.master_step_ns, k % H)
        else:
            cuts = np.sort(rng.choice(np.arange(1, n), 30, replace=False))
            for a, b in zip(np.r_[0, cuts], np.r_[cuts, n]):
                rec.sample_block(ks[a:b] * system.master_step_ns, ks[a:b] % H, rows[a:b])
        rec.stop(int(ks[-1] * system.master_step_ns), "completed")
        logs[how] = read_log(path)
    for name in ("plant", "controller", "slow"):
        one, blocks = logs["one"][name], logs["blocks"][name]
        assert len(one) > 0
        np.testing.assert_array_equal(one.t_ns, blocks.t_ns)
        np.testing.assert_array_equal(one.values, blocks.values)
    assert len(logs["one"]["slow"]) == len(ks[ks % 3 == 0])

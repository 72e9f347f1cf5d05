"""Wire contracts: golden msgpack files, field-naming validation, arrays, the registry."""

from __future__ import annotations

import inspect

import msgpack
import numpy as np
import pytest

from hsgnav.contracts import CHANNELS, ContractError, decode, encode
from hsgnav.contracts import messages as m
from hsgnav.contracts.arrays import NDArray
from hsgnav.contracts.registry import Kind, check_chunk
from tests.golden.samples import HERE as GOLDEN_DIR
from tests.golden.samples import SAMPLES


def unpack(data: bytes):
    """Plain msgpack, as another language would read it (int map keys allowed)."""
    return msgpack.unpackb(data, strict_map_key=False)


def message_types() -> list[type]:
    return [t for _, t in inspect.getmembers(m, inspect.isclass)
            if issubclass(t, m.Message) and t is not m.Message]


def test_every_wire_type_has_a_golden_file():
    covered = {type(s) for s in SAMPLES.values()}
    missing = [t.__name__ for t in message_types() if t not in covered]
    assert missing == []


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_golden_file_decodes_to_the_sample_and_encodes_back_byte_for_byte(name):
    golden = (GOLDEN_DIR / f"{name}.msgpack").read_bytes()
    sample = SAMPLES[name]
    assert decode(golden, type(sample)) == sample
    assert encode(sample) == golden


def test_older_golden_files_still_decode_after_additive_changes():
    history = sorted((GOLDEN_DIR / "history").glob("*.msgpack"))
    assert history, "the observation grew fields in @v1; its first encoding is kept"
    for path in history:
        name = path.name.split(".")[0]
        sample = SAMPLES[name]
        old = decode(path.read_bytes(), type(sample))
        shared = unpack(path.read_bytes()).keys()
        for field in shared:
            assert getattr(old, field) == getattr(sample, field), (path.name, field)


def test_wire_format_is_plain_msgpack_maps_with_arrays_as_bytes_dtype_shape():
    raw = unpack((GOLDEN_DIR / "observation.msgpack").read_bytes())
    assert raw["step"] == 4 and raw["pose"]["yaw_rad"] == 0.5
    depth = raw["depth_m"]
    assert depth["dtype"] == "float32" and depth["shape"] == [3, 4]
    values = np.frombuffer(depth["data"], dtype="<f4").reshape(3, 4)
    assert values[2, 3] == pytest.approx(5.0)


def test_unknown_fields_are_ignored_for_additive_changes():
    raw = unpack(encode(SAMPLES["pose"]))
    raw["covariance"] = [1, 2, 3]
    assert decode(msgpack.packb(raw), m.Pose) == SAMPLES["pose"]


@pytest.mark.parametrize("mutate, field", [
    (lambda r: r.pop("step"), "step"),
    (lambda r: r.update(step="four"), "step"),
    (lambda r: r.update(action="jump"), "action"),
    (lambda r: r.update(episode_uid=None), "episode_uid"),
])
def test_invalid_step_request_names_the_field(mutate, field):
    raw = unpack(encode(SAMPLES["step_request"]))
    mutate(raw)
    with pytest.raises(ContractError) as info:
        decode(msgpack.packb(raw), m.StepRequest)
    assert info.value.field == field
    assert field in str(info.value)


def test_nested_missing_field_is_named_with_its_path():
    raw = unpack(encode(SAMPLES["reset_request"]))
    del raw["episode"]["scene_id"]
    with pytest.raises(ContractError) as info:
        decode(msgpack.packb(raw), m.ResetRequest)
    assert info.value.field == "episode.scene_id"


def test_domain_validation_names_the_field():
    raw = unpack(encode(SAMPLES["reset_request"]))
    raw["episode"]["task"] = "pointnav"
    with pytest.raises(ContractError) as info:
        decode(msgpack.packb(raw), m.ResetRequest)
    assert info.value.field == "episode.task"


@pytest.mark.parametrize("mutate, field", [
    (lambda r: r["goal"]["relations"][0].update(kind="above"), "goal.relations[0].kind"),
    (lambda r: r["goal"]["relations"][0].update(category=""), "goal.relations[0].category"),
    (lambda r: r["goal"]["attributes"].update(smell="musty"), "goal.attributes"),
    (lambda r: r["goal"].update(category=" "), "goal.category"),
])
def test_a_bad_textnav_goal_names_its_field(mutate, field):
    raw = unpack(encode(m.VerifyRequest(
        target="t", description="d", goal=SAMPLES["goal"])))
    mutate(raw)
    with pytest.raises(ContractError) as info:
        decode(msgpack.packb(raw), m.VerifyRequest)
    assert info.value.field == field


def test_observation_with_inconsistent_array_is_rejected():
    raw = unpack(encode(SAMPLES["observation"]))
    raw["depth_m"]["shape"] = [3, 5]
    with pytest.raises(ContractError) as info:
        decode(msgpack.packb(raw), m.Observation)
    assert info.value.field == "depth_m"
    raw = unpack(encode(SAMPLES["observation"]))
    raw["rgb"]["dtype"] = "float32"
    raw["rgb"]["data"] = raw["rgb"]["data"] * 4
    with pytest.raises(ContractError) as info:
        decode(msgpack.packb(raw), m.Observation)
    assert info.value.field == "rgb"


@pytest.mark.parametrize("payload", [b"", b"\xc1", b"\x92\x01\x02", b"\xa3abc", b"\x80"])
def test_garbage_is_a_contract_error_not_a_crash(payload):
    with pytest.raises(ContractError):
        decode(payload, m.StepRequest)


def test_random_bytes_never_escape_as_another_exception():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        payload = rng.integers(0, 256, size=int(rng.integers(0, 64)), dtype=np.uint8).tobytes()
        for message_type in (m.StepRequest, m.ResetRequest, m.Observation):
            try:
                decode(payload, message_type)
            except ContractError:
                pass


def test_ndarray_round_trip_is_little_endian_and_zero_copy():
    a = np.arange(12, dtype=">i4").reshape(3, 4)  # big-endian input
    wire = NDArray.from_numpy(a)
    assert wire.data[:4] == b"\x00\x00\x00\x00" and wire.data[4:8] == b"\x01\x00\x00\x00"
    back = wire.to_numpy()
    assert back.dtype == np.dtype("<i4") and np.array_equal(back, a)
    with pytest.raises(ValueError, match="wire dtype"):
        NDArray.from_numpy(np.zeros(2, dtype=np.complex64))


def test_registry_keys_are_versioned_and_scoped_by_robot():
    for ch in CHANNELS.values():
        key = ch.key("r7")
        assert key.startswith("hsgnav/@v1/r7/")
        if ch.kind is Kind.RPC:
            assert ch.reply_type is not None and "/@rpc/" in key
    assert CHANNELS["sim.observation"].block  # frames never use Zenoh's DROP
    for bad in ("", "a/b", "r*", "@x", "a b"):
        with pytest.raises(ValueError):
            check_chunk(bad, "robot")


@pytest.mark.parametrize("mutate, field", [
    (lambda r: r.update(cell_m=1e-9), "cell_m"),
    (lambda r: r.update(origin_xy_m=[1e7, 0.0]), "origin_xy_m"),
    (lambda r: r["pose"].update(x_m=float("nan")), "pose"),
    (lambda r: r["occupancy"].update(shape=[0, 0]), "occupancy"),
    (lambda r: r["occupancy"].update(shape=[20_001, 3]), "occupancy"),
    (lambda r: r["occupancy"].update(dtype="no-such-type"), "dtype"),
])
def test_a_map_update_out_of_range_is_refused_before_anything_is_allocated(mutate, field):
    """issue 26: cell_m 1e-9, a 0 x 0 grid or a pose at 1e7 m killed the services."""
    raw = unpack(encode(SAMPLES["map_update"]))
    mutate(raw)
    with pytest.raises(ContractError) as info:
        decode(msgpack.packb(raw), m.MapUpdate)
    assert info.value.field.startswith(field)


def test_a_zlib_bomb_is_refused_before_it_inflates():
    import zlib

    bomb = m.CompressedArray(dtype="uint8", shape=[10, 10], codec="zlib",
                             data=zlib.compress(b"\0" * 50_000_000))
    with pytest.raises(ValueError, match="inflates past the 100 bytes"):
        bomb.to_numpy()
    huge = m.CompressedArray(dtype="float64", shape=[100_000, 100_000], codec="zlib",
                             data=zlib.compress(b"\0"))
    with pytest.raises(ValueError, match="^shape:"):
        huge.validate()
    ok = m.CompressedArray.from_numpy(np.arange(12, dtype=np.uint16).reshape(3, 4))
    assert ok.to_numpy()[2, 3] == 11


def test_an_observation_far_outside_any_house_is_refused():
    raw = unpack(encode(SAMPLES["observation"]))
    raw["pose"]["x_m"] = 1e7
    with pytest.raises(ContractError) as info:
        decode(msgpack.packb(raw), m.Observation)
    assert info.value.field == "pose"

"""Property tests of both decoders: never raise, resynchronise, lose no good frame."""
from __future__ import annotations

import struct

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge import morphogear, ticks

SETTINGS = settings(max_examples=120, deadline=None, derandomize=True)

# Frames as the link carries them. morphogear data stays in servo ranges (0..360 degrees),
# as the encoder guarantees, so no 0xFF pair inside a frame can pose as a header. (A
# negative load in a torque reply is FF xx on the wire: with an 8-bit checksum and no
# escaping, the morphogear link cannot rule out a false frame there; docs/protocol.md.)
mg_frames = st.one_of(
    st.lists(st.integers(0, 360), min_size=12, max_size=12).map(morphogear.encode_mx),
    st.lists(st.integers(0, 300), min_size=4, max_size=4).map(morphogear.encode_ax),
    st.lists(st.integers(0, 1023), min_size=16, max_size=16).map(morphogear.encode_speeds),
    st.sampled_from([morphogear.READ_TORQUES, morphogear.TORQUE_ENABLE, morphogear.REBOOT,
                     morphogear.SET_MX]).map(morphogear.reply_ack),
    st.lists(st.integers(0, 1023), min_size=16, max_size=16).map(morphogear.torque_reply),
)
tk_frames = st.one_of(
    st.builds(ticks.encode_goal, st.dictionaries(st.integers(1, 16), st.integers(0, 4095),
                                                 min_size=1), st.integers(0, 255)),
    st.builds(ticks.encode_heartbeat, st.integers(0, 255)),
    st.builds(ticks.encode_torque, st.booleans(), st.integers(0, 255)),
    st.builds(ticks.encode_status, st.integers(0, 255), st.integers(0, 15), st.integers(0, 255),
              st.lists(st.integers(0, 4095), min_size=16, max_size=16),
              st.lists(st.integers(0, 255), min_size=16, max_size=16)),
)
PROFILES = {"morphogear": (morphogear.Decoder, mg_frames, morphogear.MAX_FRAME, b"\xff"),
            "ticks": (ticks.Decoder, tk_frames, ticks.MAX_FRAME, b"\xa5")}
# Garbage that contains no header start byte can never pose as a frame.
mg_garbage = st.binary(max_size=40).map(lambda b: b.replace(b"\xff", b"\x00"))
tk_garbage = st.binary(max_size=40).map(lambda b: b.replace(b"\xa5", b"\x00"))


def as_tuples(frames):
    return [(f.cmd, f.data) for f in frames]


def expected(raw: bytes, profile: str):
    decoder_class = PROFILES[profile][0]
    return as_tuples(decoder_class().feed(raw))


def chunked(decoder, data: bytes, cuts: list[int]):
    out, last = [], 0
    for cut in sorted(c % (len(data) + 1) for c in cuts) + [len(data)]:
        out += decoder.feed(data[last:cut])
        last = cut
    return out


@SETTINGS
@given(st.binary(max_size=600), st.sampled_from(list(PROFILES)))
def test_random_bytes_never_raise_and_are_accounted_for(data, profile):
    decoder = PROFILES[profile][0]()
    frames = decoder.feed(data)
    consumed = sum(len(f.data) for f in frames) + len(frames) * (
        5 if profile == "morphogear" else ticks.OVERHEAD)
    assert consumed + decoder.counts.bytes_discarded + len(decoder.buffer) == len(data)


@SETTINGS
@given(st.data(), st.sampled_from(list(PROFILES)))
def test_random_chunking_gives_the_same_frames(data, profile):
    decoder_class, frames_strategy, _, _ = PROFILES[profile]
    frames = data.draw(st.lists(frames_strategy, min_size=1, max_size=6))
    raw = b"".join(frames)
    cuts = data.draw(st.lists(st.integers(0, 10_000), max_size=12))
    assert as_tuples(chunked(decoder_class(), raw, cuts)) == expected(raw, profile)
    assert len(expected(raw, profile)) == len(frames)


@SETTINGS
@given(st.data(), st.sampled_from(list(PROFILES)))
def test_interleaved_garbage_loses_no_frame(data, profile):
    decoder_class, frames_strategy, _, _ = PROFILES[profile]
    garbage = mg_garbage if profile == "morphogear" else tk_garbage
    frames = data.draw(st.lists(frames_strategy, min_size=1, max_size=5))
    raw = b"".join(data.draw(garbage) + f for f in frames) + data.draw(garbage)
    cuts = data.draw(st.lists(st.integers(0, 10_000), max_size=8))
    decoder = decoder_class()
    got = as_tuples(chunked(decoder, raw, cuts))
    assert got == as_tuples(decoder_class().feed(b"".join(frames)))
    assert decoder.counts.bytes_discarded == len(raw) - len(b"".join(frames)) - len(decoder.buffer)


@SETTINGS
@given(st.data(), st.sampled_from(list(PROFILES)))
def test_truncated_frame_does_not_hide_the_next(data, profile):
    decoder_class, frames_strategy, max_frame, _ = PROFILES[profile]
    broken = data.draw(frames_strategy)
    cut = data.draw(st.integers(1, len(broken) - 1))
    good = data.draw(st.lists(frames_strategy, min_size=1, max_size=4))
    # Idle filler (no header byte) after the good frames: at most one frame length of later
    # bytes is what a truncated header can hold a good frame back for.
    raw = broken[:cut] + b"".join(good) + bytes(max_frame)
    got = as_tuples(decoder_class().feed(raw))
    assert got == as_tuples(decoder_class().feed(b"".join(good)))


@SETTINGS
@given(st.data(), st.sampled_from(list(PROFILES)))
def test_a_bit_flip_rejects_only_the_flipped_frame(data, profile):
    decoder_class, frames_strategy, max_frame, _ = PROFILES[profile]
    frames = data.draw(st.lists(frames_strategy, min_size=2, max_size=5))
    victim = data.draw(st.integers(0, len(frames) - 1))
    flipped = bytearray(frames[victim])
    index = data.draw(st.integers(0, len(flipped) - 1))
    flipped[index] ^= 1 << data.draw(st.integers(0, 7))
    raw = b"".join(frames[:victim]) + bytes(flipped) + b"".join(frames[victim + 1:]) + bytes(max_frame)
    decoder = decoder_class()
    got = as_tuples(decoder.feed(raw))
    others = frames[:victim] + frames[victim + 1:]
    assert got == as_tuples(decoder_class().feed(b"".join(others)))


def test_torque_reply_with_ff_bytes_in_data_still_decodes():
    reply = morphogear.torque_reply([-1] * 16)  # int16 -1 is FF FF: a header inside DATA
    assert as_tuples(morphogear.Decoder().feed(b"\x00" + reply)) == [(4, struct.pack("<16h", *[-1] * 16))]

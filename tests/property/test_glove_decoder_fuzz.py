"""Property tests of the glove decoder (the million-case run is `handpilot bench glove --fuzz`)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_host.fuzz import check_case, make_case, run_fuzz
from firmware_host.protocol import SPECS, Framing, GloveDecoder, encode_frame


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=2000), st.lists(st.integers(1, 300), min_size=1, max_size=20))
def test_arbitrary_bytes_never_crash_and_every_frame_is_valid(data, cuts):
    dec = GloveDecoder()
    out, i, k = [], 0, 0
    while i < len(data):
        n = cuts[k % len(cuts)]
        out += dec.feed(data[i:i + n])
        i += n
        k += 1
    out += dec.flush()
    for f in out:
        fb = encode_frame(f.counter, f.values, f.framing)
        assert data[f.stream_offset:f.stream_offset + len(fb)] == fb
    assert dec.stats.frames == len(out) and dec.stats.bytes_in == len(data)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([Framing.U, Framing.Z]), st.integers(2, 8), st.integers(0, 2**32 - 1),
       st.integers(0, 79), st.integers(1, 255), st.binary(max_size=60))
def test_one_corrupted_byte_and_a_junk_prefix_lose_only_that_frame(framing, n, seed, pos, xor, prefix):
    rng = np.random.default_rng(seed)
    vals = [tuple(int(v) for v in rng.integers(-32768, 32768, 36)) for _ in range(n)]
    frames = [bytearray(encode_frame(i % 200, v, framing)) for i, v in enumerate(vals)]
    k = int(rng.integers(0, n))
    frames[k][min(pos, SPECS[framing].length - 1)] ^= xor
    dec = GloveDecoder()
    data = prefix + b"".join(bytes(f) for f in frames)
    out = dec.feed(data) + dec.flush()
    got = [f.values for f in out]
    # every intact frame after the damaged one comes back (resync within one frame)
    want_after = vals[k + 1:]
    if len(want_after) >= 2:  # a lone unconfirmed last frame is taken on its checksum only
        assert got[len(got) - len(want_after):] == want_after
    assert vals[k] not in got or vals.count(vals[k]) > 1


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_generated_corruptions_hold_the_invariants(seed):
    rng = np.random.default_rng(seed)
    case = make_case(rng)
    assert check_case(rng, *case) == ""


def test_a_small_fuzz_run_is_clean():
    rep = run_fuzz(3000, seed=12345)
    assert rep.cases == 3000 and rep.failures == 0, rep.first_failure

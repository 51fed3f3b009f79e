"""Decoder fuzzing: generated and corrupted glove byte streams, fed in random chunks.

Used by the hypothesis tests (small) and `handpilot bench glove --fuzz N` (a million cases). Each
case checks the decoder's invariants: it never raises, every frame it emits passes its own
checksum/trailer/header checks, its statistics add up, its buffer stays bounded, and — for
streams with one localised corruption — every intact frame from the second one after the damage
on is recovered with its exact values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_host.protocol import SPECS, Framing, GloveDecoder, encode_frame

KINDS = ("random", "flip", "truncate", "insert", "delete", "false_header", "mixed")


@dataclass
class FuzzReport:
    cases: int = 0
    bytes: int = 0
    frames: int = 0
    failures: int = 0
    first_failure: str = ""

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _frames(rng: np.random.Generator, n: int, framing: Framing) -> tuple[list[bytes], list[tuple[int, ...]]]:
    start = int(rng.integers(0, 200))
    vals = [tuple(int(v) for v in rng.integers(-32768, 32768, 36)) for _ in range(n)]
    if rng.random() < 0.2:  # payloads full of 0x5A / header bytes: the hard case for the search
        vals = [tuple(0x5A5A if rng.random() < 0.3 else v for v in vs) for vs in vals]
    return [encode_frame((start + i) % 200, v, framing) for i, v in enumerate(vals)], vals


def _valid(frame_bytes: bytes, framing: Framing) -> bool:
    spec = SPECS[framing]
    ci = spec.checksum_index
    return (len(frame_bytes) == spec.length and frame_bytes.startswith(spec.header)
            and sum(frame_bytes[:ci]) % 256 == frame_bytes[ci]
            and frame_bytes[ci + 1:] == spec.trailer)


def make_case(rng: np.random.Generator) -> tuple[bytes, list[tuple[int, ...]], int | None, Framing]:
    """(stream, original values, index of the first frame that must be recovered or None, framing)."""
    framing = Framing.U if rng.random() < 0.5 else Framing.Z
    kind = KINDS[int(rng.integers(0, len(KINDS)))]
    if kind == "random":
        n = int(rng.integers(0, 400))
        return rng.integers(0, 256, n).astype(np.uint8).tobytes(), [], None, framing
    nf = int(rng.integers(1, 6))
    frames, vals = _frames(rng, nf, framing)
    k = int(rng.integers(0, nf))
    L = SPECS[framing].length
    bad = bytearray(frames[k])
    if kind == "flip":
        i = int(rng.integers(0, L))
        bad[i] ^= int(rng.integers(1, 256))
    elif kind == "truncate":
        bad = bad[: int(rng.integers(0, L))]
    elif kind == "insert":
        i = int(rng.integers(0, L + 1))
        bad[i:i] = rng.integers(0, 256, int(rng.integers(1, 40))).astype(np.uint8).tobytes()
    elif kind == "delete":
        i = int(rng.integers(0, L))
        del bad[i:i + int(rng.integers(1, 20))]
    elif kind == "false_header":
        i = int(rng.integers(0, L))
        bad[i:i] = SPECS[framing].header
    else:  # mixed: a bit of everything, no recovery promise
        out = bytearray()
        for f in frames:
            f = bytearray(f)
            if rng.random() < 0.5:
                f[int(rng.integers(0, len(f)))] ^= int(rng.integers(1, 256))
            if rng.random() < 0.3:
                f = f[: int(rng.integers(0, len(f)))]
            out += f + rng.integers(0, 256, int(rng.integers(0, 5))).astype(np.uint8).tobytes()
        return bytes(out), vals, None, framing
    prefix = rng.integers(0, 256, int(rng.integers(0, 90))).astype(np.uint8).tobytes()
    stream = prefix + b"".join(frames[:k]) + bytes(bad) + b"".join(frames[k + 1:])
    # After the damaged frame the decoder is searching; it needs two intact frames in a row to
    # lock, so frames from k+1 on are promised only when the decoder can confirm k+1 by k+2, or
    # k+1 is the last (flush accepts it). Random prefix bytes may also hide earlier frames' lock,
    # so only frames after the damage are checked.
    return stream, vals, k + 1, framing


def check_case(rng: np.random.Generator, stream: bytes, vals, must_from: int | None, framing: Framing) -> str:
    """'' when every invariant holds, else what broke."""
    return check_case_frames(rng, stream, vals, must_from, framing)[0]


def check_case_frames(rng: np.random.Generator, stream: bytes, vals, must_from: int | None,
                      framing: Framing) -> tuple[str, int]:
    dec = GloveDecoder(None if rng.random() < 0.5 else framing, max_buffer_bytes=8192)
    out = []
    i = 0
    while i < len(stream):
        n = int(rng.integers(1, 160))
        out += dec.feed(stream[i:i + n])
        i += n
        if len(dec._buf) > 4 * 8192:
            return "buffer unbounded", len(out)
    out += dec.flush()
    st = dec.stats
    if st.frames != len(out) or st.bytes_in != len(stream):
        return "stats inconsistent", len(out)
    for f in out:
        fb = encode_frame(f.counter, f.values, f.framing)
        if not _valid(fb, f.framing) or stream[f.stream_offset:f.stream_offset + len(fb)] != fb:
            return f"emitted a frame not present in the stream at offset {f.stream_offset}", len(out)
    # A lone last frame after the damage has nothing after it to confirm it: flush() takes it on
    # its checksum alone, and in the Z framing a run of 0x5A bytes can offer an earlier false header
    # that passes by chance (PROTOCOL.md §2). Recovery is promised from two frames on.
    if must_from is not None and len(vals) - must_from >= 2:
        got = [f.values for f in out]
        want = vals[must_from:]
        if got[-len(want):] != want:
            return f"intact frames after the damage not recovered ({len(want)} expected)", len(out)
    return "", len(out)


def run_fuzz(n_cases: int, seed: int = 0, progress=None) -> FuzzReport:
    rng = np.random.default_rng(seed)
    rep = FuzzReport()
    for c in range(n_cases):
        stream, vals, must_from, framing = make_case(rng)
        try:
            err, n_frames = check_case_frames(rng, stream, vals, must_from, framing)
        except Exception as exc:  # a crash is the failure this exists to find
            err, n_frames = f"raised {type(exc).__name__}: {exc}", 0
        rep.cases += 1
        rep.bytes += len(stream)
        rep.frames += n_frames
        if err:
            rep.failures += 1
            if not rep.first_failure:
                rep.first_failure = f"case {c}: {err}"
        if progress and (c + 1) % 50000 == 0:
            progress(c + 1, rep)
    return rep

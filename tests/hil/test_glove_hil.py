"""With a real glove attached (HANDPILOT_HIL=1, HANDPILOT_GLOVE_PORT or /dev/handpilot-glove)."""

from __future__ import annotations

import os
import time

import pytest

pytestmark = pytest.mark.hil


def test_real_glove_streams_valid_frames_at_its_rate():
    from firmware_host.protocol import GloveDecoder
    from firmware_host.transport import SerialTransport

    port = os.environ.get("HANDPILOT_GLOVE_PORT", "/dev/handpilot-glove")
    tr = SerialTransport(port, int(os.environ.get("HANDPILOT_GLOVE_BAUD", "460800")))
    tr.start()
    try:
        assert tr.wait_connected(5.0), tr.stats.last_error
        dec = GloveDecoder()
        t0 = time.monotonic()
        while time.monotonic() - t0 < 3.0:
            for _, data in tr.take():
                dec.feed(data)
            time.sleep(0.02)
    finally:
        tr.close()
    rate = dec.stats.frames / 3.0
    assert rate > 100, dec.stats.as_dict()
    assert dec.stats.checksum_errors <= 0.01 * dec.stats.frames

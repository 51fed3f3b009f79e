"""MAVLink 2 messages pymavlink's dialect does not define, packed by hand.

PX4 sends EVENT (410) and CURRENT_EVENT_SEQUENCE (411) all the time; the installed pymavlink
decodes them as UNKNOWN_410 / UNKNOWN_411. The simulator sends them too so that the link's
handling of unknown messages is exercised with realistic bytes. The CRC_EXTRA of each message is
computed from its field list exactly as the MAVLink generator does (name, then each wire-ordered
field's type and name, plus array length), so a peer whose dialect does know them accepts them.
"""

from __future__ import annotations

import struct
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as _d

EVENT_ID = 410
CURRENT_EVENT_SEQUENCE_ID = 411

# Wire order (largest type first, stable), as in MAVLink common.xml.
_EVENT_FIELDS = (("uint32_t", "id", 0), ("uint32_t", "event_time_boot_ms", 0), ("uint16_t", "sequence", 0),
                 ("uint8_t", "destination_component", 0), ("uint8_t", "destination_system", 0),
                 ("uint8_t", "log_levels", 0), ("uint8_t", "arguments", 40))
_CES_FIELDS = (("uint16_t", "sequence", 0), ("uint8_t", "flags", 0))


def crc_extra(name: str, fields: tuple[tuple[str, str, int], ...]) -> int:
    crc = _d.x25crc((name + " ").encode())
    for type_, fname, array_len in fields:
        crc.accumulate((type_ + " ").encode())
        crc.accumulate((fname + " ").encode())
        if array_len:
            crc.accumulate(bytes([array_len]))
    return (crc.crc & 0xFF) ^ (crc.crc >> 8)


EVENT_CRC_EXTRA = crc_extra("EVENT", _EVENT_FIELDS)                                   # 160
CURRENT_EVENT_SEQUENCE_CRC_EXTRA = crc_extra("CURRENT_EVENT_SEQUENCE", _CES_FIELDS)   # 106


class RawMessage(_d.MAVLink_message):
    """A message given as its payload bytes; packed (header, sequence, CRC, signature) by pymavlink."""

    def __init__(self, msg_id: int, name: str, payload: bytes, crc_extra_value: int) -> None:
        _d.MAVLink_message.__init__(self, msg_id, name)
        self._fieldnames = []
        self._raw_payload = bytes(payload)
        self._crc_extra_value = crc_extra_value

    def pack(self, mav: Any, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self._crc_extra_value, self._raw_payload, force_mavlink1=False)

    @staticmethod
    def event(destination_system: int, event_id: int, boot_ms: int, sequence: int) -> "RawMessage":
        payload = struct.pack("<IIHBBB40s", event_id & 0xFFFFFFFF, boot_ms & 0xFFFFFFFF, sequence & 0xFFFF,
                              0, destination_system & 0xFF, 0x66, b"")
        return RawMessage(EVENT_ID, "EVENT", payload, EVENT_CRC_EXTRA)

    @staticmethod
    def current_event_sequence(sequence: int) -> "RawMessage":
        return RawMessage(CURRENT_EVENT_SEQUENCE_ID, "CURRENT_EVENT_SEQUENCE", struct.pack("<HB", sequence & 0xFFFF, 0),
                          CURRENT_EVENT_SEQUENCE_CRC_EXTRA)

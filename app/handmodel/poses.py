"""Per-gesture joint-angle ranges: each gesture is a state per finger plus a thumb state.

A finger state is a range of flexion angles (MCP, PIP, DIP; degrees; + curls towards the palm).
A thumb state is either a range of direction/flexion angles (the thumb points somewhere) or a
contact target (the thumb tip rests on a named spot, solved by inverse kinematics).
`rng=None` takes the middle of every range, so the canonical poses are deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

# Finger flexion ranges (mcp, pip, dip), degrees.
FINGER_STATES: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    "ext": ((-5.0, 12.0), (0.0, 12.0), (0.0, 10.0)),      # straight
    "curl": ((65.0, 95.0), (85.0, 110.0), (35.0, 65.0)),  # closed into the fist
    "half": ((25.0, 55.0), (30.0, 70.0), (15.0, 45.0)),   # half closed (transitions, C shapes)
    "hook": ((28.0, 50.0), (45.0, 75.0), (25.0, 50.0)),   # index of OK / O, tip meets the thumb
    "claw": ((-5.0, 20.0), (60.0, 95.0), (40.0, 70.0)),   # knuckles straight, fingers bent
    "flat": ((70.0, 95.0), (0.0, 15.0), (0.0, 10.0)),     # bent 90° at the knuckles only
}

# Thumb states with angles: azimuth from the hand's long axis towards the thumb side, elevation
# towards the palm side, MCP flexion, IP flexion; degrees.
THUMB_ANGLE_STATES: dict[str, tuple[tuple[float, float], ...]] = {
    "out": ((35.0, 60.0), (15.0, 35.0), (0.0, 15.0), (0.0, 15.0)),  # open palm, counting thumb
    "up": ((62.0, 88.0), (5.0, 25.0), (0.0, 10.0), (0.0, 12.0)),    # thumbs-up: abducted sideways
    "along": ((8.0, 22.0), (8.0, 25.0), (0.0, 15.0), (0.0, 15.0)),  # alongside the index (ASL G/Q)
}
# Thumb states solved by IK: the tip goes to a spot computed from the finger landmarks.
THUMB_TARGET_STATES = ("wrap", "side", "palm", "ok", "pinky", "o")


@dataclass(frozen=True)
class PoseSpec:
    fingers: tuple[str, str, str, str]  # index, middle, ring, pinky
    thumb: str
    # Multiplier of the hand's resting splay, and an extra V opening between index and middle (deg).
    spread: tuple[float, float] = (0.7, 1.3)
    v_open_deg: tuple[float, float] = (0.0, 0.0)
    # In-plane rotation of the canonical pose (deg, + = clockwise in the image for a right hand).
    base_yaw_deg: float = 0.0


# Vocabulary poses. THREE has two accepted forms (people count both ways).
VOCAB_POSES: dict[str, tuple[PoseSpec, ...]] = {
    "ONE": (PoseSpec(("ext", "curl", "curl", "curl"), "wrap"),),
    "TWO": (PoseSpec(("ext", "ext", "curl", "curl"), "wrap", v_open_deg=(6.0, 16.0)),),
    "THREE": (PoseSpec(("ext", "ext", "ext", "curl"), "pinky", spread=(0.8, 1.5)),
              PoseSpec(("ext", "ext", "curl", "curl"), "out", v_open_deg=(4.0, 14.0))),
    "FOUR": (PoseSpec(("ext", "ext", "ext", "ext"), "palm", spread=(0.3, 1.3)),),
    "FIVE": (PoseSpec(("ext", "ext", "ext", "ext"), "out", spread=(0.9, 1.8)),),
    "OK": (PoseSpec(("hook", "ext", "ext", "ext"), "ok", spread=(0.9, 1.6)),),
    "ROCK": (PoseSpec(("ext", "curl", "curl", "ext"), "wrap", spread=(1.0, 1.8)),),
    "THUMBS_UP": (PoseSpec(("curl", "curl", "curl", "curl"), "up", base_yaw_deg=-80.0),),
    "FIST": (PoseSpec(("curl", "curl", "curl", "curl"), "wrap"),
             PoseSpec(("curl", "curl", "curl", "curl"), "side")),
}

# Named non-vocabulary poses (the reject class is trained on these and on transitions).
NONE_POSES: dict[str, PoseSpec] = {
    "NONE_L": PoseSpec(("ext", "curl", "curl", "curl"), "up"),
    "NONE_Y": PoseSpec(("curl", "curl", "curl", "ext"), "up"),
    "NONE_ILY": PoseSpec(("ext", "curl", "curl", "ext"), "up"),
    "NONE_PINKY": PoseSpec(("curl", "curl", "curl", "ext"), "wrap"),
    "NONE_MIDDLE": PoseSpec(("curl", "ext", "curl", "curl"), "wrap"),
    "NONE_U": PoseSpec(("ext", "ext", "curl", "curl"), "wrap", spread=(0.0, 0.3), v_open_deg=(-4.0, -1.0)),
    "NONE_C": PoseSpec(("half", "half", "half", "half"), "out"),
    "NONE_O": PoseSpec(("hook", "hook", "hook", "hook"), "o"),
    "NONE_CLAW": PoseSpec(("claw", "claw", "claw", "claw"), "out"),
    "NONE_FLAT": PoseSpec(("flat", "flat", "flat", "flat"), "palm"),
    "NONE_X": PoseSpec(("claw", "curl", "curl", "curl"), "wrap"),
    "NONE_HALF": PoseSpec(("half", "half", "curl", "curl"), "wrap"),
    "NONE_G": PoseSpec(("ext", "curl", "curl", "curl"), "along", base_yaw_deg=-80.0),
}

GESTURE_NAMES = tuple(VOCAB_POSES) + ("NONE",) + tuple(NONE_POSES)

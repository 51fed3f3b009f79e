"""Hand shape: bone lengths and palm layout of one (synthetic) person's right hand, in metres.

The numbers are rounded adult averages (hand length wrist→middle tip about 0.19 m, palm width at
the knuckles about 0.08 m). `random_shape` varies overall size, palm width, finger proportions and
resting splay so a classifier trained on the model does not learn one hand.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

FINGERS = ("index", "middle", "ring", "pinky")


@dataclass(frozen=True)
class HandShape:
    """A right hand in its own neutral frame (camera frame of the neutral pose, wrist at the origin).

    Neutral frame: x right (towards the thumb for a right hand with the palm facing the camera),
    y down (fingers point to -y), z forward (the back of the hand faces +z, fingers curl to -z).
    """

    # Knuckle (MCP) positions (x, y) relative to the wrist, index → pinky, metres.
    mcp_xy_m: tuple[tuple[float, float], ...] = ((0.031, -0.090), (0.010, -0.094),
                                                 (-0.010, -0.089), (-0.029, -0.080))
    # Phalanx lengths (proximal, middle, distal) per finger, index → pinky, metres.
    phalanx_m: tuple[tuple[float, float, float], ...] = ((0.040, 0.024, 0.020), (0.045, 0.028, 0.021),
                                                         (0.042, 0.027, 0.021), (0.033, 0.019, 0.018))
    # Resting abduction (splay) of each finger from the hand's long axis, degrees, + towards the thumb.
    splay_deg: tuple[float, ...] = (6.0, -1.0, -6.0, -12.0)
    # Thumb carpometacarpal joint (landmark 1) relative to the wrist (x, y, z), metres.
    thumb_cmc_m: tuple[float, float, float] = (0.021, -0.022, -0.006)
    # Thumb metacarpal (1→2), proximal (2→3), distal (3→4), metres.
    thumb_m: tuple[float, float, float] = (0.036, 0.031, 0.027)
    # Arch of the knuckles: middle and ring MCPs sit this far towards the back of the hand (+z).
    knuckle_arch_m: float = 0.002

    def scaled(self, factor: float) -> "HandShape":
        return replace(
            self,
            mcp_xy_m=tuple((x * factor, y * factor) for x, y in self.mcp_xy_m),
            phalanx_m=tuple(tuple(v * factor for v in f) for f in self.phalanx_m),  # type: ignore[misc]
            thumb_cmc_m=tuple(v * factor for v in self.thumb_cmc_m),  # type: ignore[arg-type]
            thumb_m=tuple(v * factor for v in self.thumb_m),  # type: ignore[arg-type]
            knuckle_arch_m=self.knuckle_arch_m * factor,
        )


DEFAULT_SHAPE = HandShape()


def random_shape(rng: np.random.Generator, *, size_range: tuple[float, float] = (0.82, 1.15)) -> HandShape:
    """A plausible hand: size, palm width, per-finger length and splay drawn around the average."""
    base = DEFAULT_SHAPE
    width = rng.uniform(0.88, 1.12)     # palm width relative to its length
    palm_len = rng.uniform(0.93, 1.07)
    mcp = tuple((x * width + rng.normal(0, 0.0015), y * palm_len + rng.normal(0, 0.002))
                for x, y in base.mcp_xy_m)
    finger_scale = rng.uniform(0.9, 1.1)
    phal = tuple(tuple(v * finger_scale * rng.uniform(0.94, 1.06) for v in f) for f in base.phalanx_m)
    splay = tuple(s * rng.uniform(0.6, 1.4) + rng.normal(0, 1.5) for s in base.splay_deg)
    tcmc = (base.thumb_cmc_m[0] * width + rng.normal(0, 0.002), base.thumb_cmc_m[1] * palm_len + rng.normal(0, 0.002),
            base.thumb_cmc_m[2] + rng.normal(0, 0.002))
    thumb_scale = rng.uniform(0.9, 1.1)
    thumb = tuple(v * thumb_scale * rng.uniform(0.94, 1.06) for v in base.thumb_m)
    shape = HandShape(mcp_xy_m=mcp, phalanx_m=phal, splay_deg=splay,  # type: ignore[arg-type]
                      thumb_cmc_m=tcmc, thumb_m=thumb, knuckle_arch_m=rng.uniform(0.0, 0.005))  # type: ignore[arg-type]
    return shape.scaled(rng.uniform(*size_range))

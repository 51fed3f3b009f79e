from __future__ import annotations

from dataclasses import dataclass

from app.config.loader import setting


@dataclass(frozen=True)
class PerceptionConfig:
    model: str = setting("full", choices=("lite", "full"), doc="MediaPipe hand model complexity")
    precision: str = setting("int8", choices=("fp32", "int8"), doc="landmark model precision")
    providers: tuple[str, ...] = setting(("CPUExecutionProvider",),
                                         doc="onnxruntime execution providers in preference order")
    intra_op_threads: int = setting(1, min=1, max=64, doc="onnxruntime intra-op threads (1 is fastest on small CPUs)")
    max_hands: int = setting(2, min=1, max=4, doc="hands tracked at once")
    operator_selection: str = setting("closest", choices=("closest", "largest", "highest"),
                                      doc="which hand is the operator when several are seen")
    mirrored_camera: bool = setting(False, doc="true if the image is a mirrored selfie view")

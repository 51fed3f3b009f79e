"""Find a model's tensors at load time, by name first and by shape second.

The models from `handpilot models build` use the names in docs/models.md (`input`, `regressors`,
`classificators`, `landmarks`, `presence`, `handedness`, `world_landmarks`); a tf2onnx conversion
keeps TFLite's `Identity*` names. Matching by role keeps the runtime working with both, and a model
whose tensors fit no role is rejected with a ModelError instead of producing garbage.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from app.errors import ModelError


@dataclass(frozen=True)
class InputSpec:
    name: str
    height: int
    width: int
    nchw: bool


def _dims(shape) -> list[int | None]:
    return [d if isinstance(d, int) else None for d in shape]


def image_input(sess, path: Path, size_px: int) -> InputSpec:
    inputs = sess.get_inputs()
    if len(inputs) != 1:
        raise ModelError(f"{path.name}: expected 1 input, found {len(inputs)}")
    inp = inputs[0]
    if inp.type != "tensor(float)":
        raise ModelError(f"{path.name}: input {inp.name} is {inp.type}, expected float32")
    d = _dims(inp.shape)
    if len(d) == 4 and d[3] == 3 and d[1] in (size_px, None):
        return InputSpec(inp.name, size_px, size_px, nchw=False)
    if len(d) == 4 and d[1] == 3 and d[2] in (size_px, None):
        return InputSpec(inp.name, size_px, size_px, nchw=True)
    raise ModelError(f"{path.name}: input {inp.name} has shape {inp.shape}, expected [1,{size_px},{size_px},3]")


def outputs_by_role(sess, path: Path, roles: dict[str, tuple[tuple[str, ...], int]]) -> dict[str, str]:
    """Map role → output name. roles: role → (accepted names, last dimension), in model output order."""
    outs = sess.get_outputs()
    found: dict[str, str] = {}
    used: set[str] = set()
    for role, (names, _) in roles.items():
        for o in outs:
            if o.name in names and o.name not in used:
                found[role] = o.name
                used.add(o.name)
                break
    # Fall back on output order among outputs with the right last dimension.
    for role, (_, last) in roles.items():
        if role in found:
            continue
        for o in outs:
            d = _dims(o.shape)
            if o.name not in used and d and d[-1] == last:
                found[role] = o.name
                used.add(o.name)
                break
        else:
            shapes = ", ".join(f"{o.name}{o.shape}" for o in outs)
            raise ModelError(f"{path.name}: no output for {role} (last dimension {last}); outputs: {shapes}. "
                             "Rebuild with `handpilot models build --force`")
    return found

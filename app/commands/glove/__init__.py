"""`handpilot glove ...` command group; each module here is one sub-command (see app/cli.py)."""

NAME = "glove"
HELP = {
    "bench": "benchmarks: speeds, sizes, rates (numbers come from here, not from timed tests)",
    "train": "train models (gestures, glove) deterministically and write their model cards",
    "eval": "evaluate models on a data folder and print JSON metrics",
    "sim": "protocol-faithful vehicle simulators (Tello UDP, MAVLink)",
    "models": "build and verify the ONNX perception models",
    "glove": "IMU data-glove tools (replay to a pty, emulator, calibration)",
    "gestures": "gesture vocabulary tools (record operator samples)",
    "config": "show or check the configuration",
}["glove"]

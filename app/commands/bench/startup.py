"""`handpilot bench startup`: time from process start to READY=1 (models loaded and warmed up).

Each run starts a fresh `handpilot service --replay VIDEO` process with a fake systemd
NOTIFY_SOCKET and measures the time until READY=1 arrives, so imports, config, model loading,
warm-up, vehicle connect and source open are all included, exactly as on the board. The input
is a short generated video file, so the camera pipeline (palm + landmark + gesture models) loads.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

NAME = "startup"
HELP = "process start → READY=1 time of the appliance, with the camera models loaded and warmed up"

TARGET_S = 2.0


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=5, help="process starts to time")
    parser.add_argument("--input", choices=("camera", "trace"), default="camera",
                        help="camera: a generated video (loads perception models); trace: hand trace only")
    parser.add_argument("--config", help="config YAML passed to the service")
    parser.add_argument("--json", action="store_true")


def _make_video(path: Path, seconds: float = 3.0, fps: int = 30) -> Path:
    import cv2
    import numpy as np

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (640, 480))
    if not writer.isOpened():
        raise RuntimeError("OpenCV cannot write an MJPG video here")
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    for i in range(int(seconds * fps)):
        writer.write(np.roll(base, i, axis=1))
    writer.release()
    return path


def _make_trace(path: Path, seconds: float = 3.0) -> Path:
    with path.open("w") as f:
        for i in range(int(seconds * 30)):
            f.write(json.dumps({"t": round(i / 30, 6), "hands": []}) + "\n")
    return path


def time_one_start(input_path: Path, config: str | None, timeout_s: float = 60.0) -> float:
    with tempfile.TemporaryDirectory() as d:
        sock_path = Path(d) / "notify"
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        sock.bind(str(sock_path))
        sock.settimeout(0.05)
        cmd = [sys.executable, "-m", "app", "service", "--replay", str(input_path)]
        if config:
            cmd += ["--config", config]
        env = dict(os.environ, NOTIFY_SOCKET=str(sock_path))
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        ready_s = None
        try:
            while time.monotonic() - t0 < timeout_s and proc.poll() is None:
                try:
                    msg = sock.recv(4096).decode()
                except socket.timeout:
                    continue
                if "READY=1" in msg.split("\n"):
                    ready_s = time.monotonic() - t0
                    break
        finally:
            proc.terminate()
            try:
                _, err = proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                _, err = proc.communicate()
            sock.close()
        if ready_s is None:
            raise RuntimeError("the service never sent READY=1: " + err.decode(errors="replace")[-800:])
        return ready_s


def main(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory() as d:
        if args.input == "camera":
            inp = _make_video(Path(d) / "startup.avi")
        else:
            inp = _make_trace(Path(d) / "startup.jsonl")
        times = []
        for i in range(args.runs):
            t = time_one_start(inp, args.config)
            times.append(t)
            print(f"run {i + 1}/{args.runs}: READY after {t * 1e3:.0f} ms", file=sys.stderr)
    result = {"input": args.input, "runs": len(times), "ready_s_median": round(statistics.median(times), 3),
              "ready_s_max": round(max(times), 3), "ready_s_min": round(min(times), 3), "target_s": TARGET_S,
              "meets_target": statistics.median(times) <= TARGET_S}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"ready to fly after {result['ready_s_median'] * 1e3:.0f} ms median "
              f"(min {result['ready_s_min'] * 1e3:.0f}, max {result['ready_s_max'] * 1e3:.0f}; "
              f"target ≤ {TARGET_S:.1f} s) over {len(times)} starts, input={args.input}")
    return 0

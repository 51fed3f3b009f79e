"""Perception maths without models: anchors, decoding, NMS, letterbox, crops, regions, handedness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.perception.anchors import ssd_anchor_centres
from app.perception.crops import (NormRect, crop_matrix, landmarks_to_rect, normalize_radians,
                                  pad_roi_to_aspect, palm_to_rect, rect_iou, transform_rect, warp_crop)
from app.perception.handedness import person_handedness
from app.perception.palm import decode_palms, letterbox, remove_letterbox, weighted_nms


def test_anchors_are_2016_cell_centres_in_mediapipe_order():
    a = ssd_anchor_centres()
    assert a.shape == (2016, 2)
    # stride 8: 24x24 cells x 2 anchors, row-major, anchors of a cell consecutive
    assert np.allclose(a[0], [0.5 / 24, 0.5 / 24]) and np.allclose(a[1], a[0])
    assert np.allclose(a[2], [1.5 / 24, 0.5 / 24])
    assert np.allclose(a[48], [0.5 / 24, 1.5 / 24])
    # stride 16: 12x12 cells x 6 anchors starting at 24*24*2
    assert np.allclose(a[1152:1158], [[0.5 / 12, 0.5 / 12]] * 6)
    assert np.allclose(a[1158], [1.5 / 12, 0.5 / 12])
    assert np.allclose(a[-1], [11.5 / 12, 11.5 / 12])


def _raw_for(anchor_idx, cx, cy, w, h, kps, n=2016):
    """Build raw regressor rows that decode to the given box (tensor-normalised)."""
    anchors = ssd_anchor_centres()
    raw = np.zeros((n, 18), np.float32)
    ax, ay = anchors[anchor_idx]
    raw[anchor_idx, :4] = [(cx - ax) * 192, (cy - ay) * 192, w * 192, h * 192]
    for k, (x, y) in enumerate(kps):
        raw[anchor_idx, 4 + 2 * k] = (x - ax) * 192
        raw[anchor_idx, 5 + 2 * k] = (y - ay) * 192
    return raw


def test_decode_applies_anchor_offsets_sigmoid_and_threshold():
    kps = [(0.5, 0.6)] + [(0.5, 0.5)] * 6
    raw = _raw_for(700, 0.52, 0.48, 0.2, 0.3, kps)
    logits = np.full((2016, 1), -10.0, np.float32)
    logits[700] = 2.0
    logits[10] = 1e6  # clipped to 100, still a (degenerate zero-size) box: rejected as empty
    scores, boxes, k = decode_palms(raw, logits, ssd_anchor_centres(), 0.5)
    assert scores.shape == (1,)
    assert scores[0] == pytest.approx(1 / (1 + math.exp(-2.0)))
    assert np.allclose(boxes[0], [0.42, 0.33, 0.62, 0.63], atol=1e-5)
    assert np.allclose(k[0, 0], [0.5, 0.6], atol=1e-5)


def test_weighted_nms_averages_overlapping_boxes_by_score_and_keeps_top_score():
    boxes = np.array([[0.1, 0.1, 0.3, 0.3], [0.12, 0.1, 0.32, 0.3], [0.6, 0.6, 0.8, 0.8]])
    kps = np.zeros((3, 7, 2))
    kps[0, 0] = [0.2, 0.2]
    kps[1, 0] = [0.22, 0.2]
    kps[2, 0] = [0.7, 0.7]
    scores = np.array([0.9, 0.6, 0.8])
    out = weighted_nms(scores, boxes, kps)
    assert [o[0] for o in out] == [0.9, 0.8]
    assert out[0][1][0] == pytest.approx((0.1 * 0.9 + 0.12 * 0.6) / 1.5)
    assert out[0][2][0, 0] == pytest.approx((0.2 * 0.9 + 0.22 * 0.6) / 1.5)
    assert np.allclose(out[1][1], boxes[2])
    assert len(weighted_nms(scores, boxes, kps, max_out=1)) == 1


def test_letterbox_pads_the_short_side_and_removal_inverts_it():
    lb = letterbox(640, 480)
    assert lb.pads == pytest.approx((0.0, 0.125, 0.0, 0.125))
    # tensor point (96, 96) is the image centre; tensor (0, 24) is the image's top-left corner
    m = lb.matrix
    assert m @ [96, 96, 1] == pytest.approx([320, 240])
    assert m @ [0, 24, 1] == pytest.approx([0, 0])
    box, kps = remove_letterbox(np.array([0.25, 0.125, 0.75, 0.875]), np.array([[0.5, 0.5]] * 7), lb.pads)
    assert box == pytest.approx([0.25, 0.0, 0.75, 1.0])
    assert kps[0] == pytest.approx([0.5, 0.5])
    _, _, pads = pad_roi_to_aspect(300, 600, 192, 192)
    assert pads == pytest.approx((0.25, 0.0, 0.25, 0.0))


def test_crop_matrix_maps_tensor_corners_to_the_rotated_rect_corners():
    m = crop_matrix(100.0, 50.0, 40.0, 40.0, math.pi / 2, 224, 224)
    # tensor centre → rect centre; tensor "up" (v decreasing) → rotated by 90° clockwise in the image
    assert m @ [112, 112, 1] == pytest.approx([100, 50])
    assert m @ [112, 0, 1] == pytest.approx([120, 50])  # top-centre of the crop lies to the right


def test_warp_crop_samples_like_opencv4_warp_perspective_on_an_axis_aligned_scale():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (64, 80, 3), dtype=np.uint8)
    m = crop_matrix(40.0, 32.0, 80.0, 64.0, 0.0, 80, 64)  # identity mapping
    assert np.array_equal(warp_crop(img, m, 80, 64, replicate=True), img)
    # zero border outside the image
    m2 = crop_matrix(40.0, 32.0, 160.0, 128.0, 0.0, 80, 64)
    out = warp_crop(img, m2, 80, 64, replicate=False)
    assert out[0, 0].tolist() == [0, 0, 0] and out[32, 40].any()


def test_palm_to_rect_rotation_scale_shift_and_square():
    # wrist below the middle knuckle: an upright hand → rotation 0
    box = np.array([0.4, 0.4, 0.6, 0.6])
    kps = np.zeros((7, 2))
    kps[0] = [0.5, 0.6]
    kps[2] = [0.5, 0.4]
    r = palm_to_rect(box, kps, 640, 480)
    assert r.rotation == pytest.approx(0.0)
    assert r.x_center == pytest.approx(0.5)
    assert r.y_center == pytest.approx(0.5 - 0.5 * 0.2)  # shift_y −0.5 of the height
    assert r.width * 640 == pytest.approx(r.height * 480)  # square in pixels
    assert r.width * 640 == pytest.approx(0.2 * 640 * 2.6)
    # fingers pointing right → rotation −90°... i.e. +90° target minus atan2(0, +dx) = π/2
    kps[0] = [0.4, 0.5]
    kps[2] = [0.6, 0.5]
    assert palm_to_rect(box, kps, 640, 640).rotation == pytest.approx(math.pi / 2)


def test_landmarks_to_rect_follows_an_upright_hand():
    lm = np.zeros((21, 3))
    lm[:, 0] = 0.5
    lm[:, 1] = np.linspace(0.7, 0.3, 21)  # all along a vertical line, wrist lowest
    lm[[1, 5, 9, 13, 17], 0] = [0.45, 0.46, 0.5, 0.54, 0.56]
    r = landmarks_to_rect(lm, 400, 400)
    assert abs(normalize_radians(r.rotation)) < 0.2
    assert r.width == pytest.approx(r.height)


def test_normalize_radians_and_transform_rect_rotated_shift():
    assert normalize_radians(3 * math.pi) == pytest.approx(-math.pi)
    assert normalize_radians(-math.pi / 2) == pytest.approx(-math.pi / 2)
    r = transform_rect(NormRect(0.5, 0.5, 0.1, 0.1, math.pi / 2), 100, 100, scale=1.0, shift_y=-0.5)
    # shift "up" in a crop rotated 90° clockwise moves right in the image
    assert r.x_center == pytest.approx(0.55) and r.y_center == pytest.approx(0.5)


def test_rect_iou():
    a = NormRect(0.5, 0.5, 0.2, 0.2)
    assert rect_iou(a, a) == pytest.approx(1.0)
    assert rect_iou(a, NormRect(0.9, 0.9, 0.1, 0.1)) == 0.0
    assert rect_iou(a, NormRect(0.6, 0.5, 0.2, 0.2)) == pytest.approx(0.1 * 0.2 / (0.08 - 0.02))


def test_handedness_is_swapped_for_unmirrored_cameras():
    assert person_handedness(0.9, mirrored_camera=True) == ("Left", pytest.approx(0.9))
    assert person_handedness(0.9, mirrored_camera=False) == ("Right", pytest.approx(0.9))
    assert person_handedness(0.2, mirrored_camera=False) == ("Left", pytest.approx(0.8))
    assert person_handedness(float("nan") if False else 1.5, mirrored_camera=True)[1] == 1.0


def test_perception_config_validates_ranges_and_cross_field_rules():
    from app.config.loader import config_from_dict
    from app.errors import ConfigError

    cfg = config_from_dict({"perception": {"model": "lite", "precision": "fp32", "max_hands": 1,
                                           "providers": ["cuda", "CPUExecutionProvider"]}})
    assert cfg.perception.model == "lite" and cfg.perception.providers == ("cuda", "CPUExecutionProvider")
    with pytest.raises(ConfigError, match="perception.model"):
        config_from_dict({"perception": {"model": "huge"}})
    with pytest.raises(ConfigError, match="min_depth_m"):
        config_from_dict({"perception": {"min_depth_m": 3.0, "max_depth_m": 2.0}})
    with pytest.raises(ConfigError, match="perception.presence_threshold"):
        config_from_dict({"perception": {"presence_threshold": 1.5}})


def test_detect_command_reports_missing_models(tmp_path, capsys):
    from app.cli import main

    bad = tmp_path / "not_an_image.jpg"
    bad.write_bytes(b"garbage")
    # no models in an empty folder: one clear line, exit code 2 (operator-facing error)
    assert main(["detect", str(bad), "--models-dir", str(tmp_path), "--json"]) == 2
    assert "handpilot models build" in capsys.readouterr().err


def test_crops_equal_opencv4_warp_perspective_like_mediapipe_cuts_them():
    """Stored crops cut by OpenCV 4.11 the way MediaPipe 0.10.21 does (tests/data/perception/)."""
    import json
    from pathlib import Path

    ref = json.loads((Path(__file__).resolve().parents[1] / "data" / "perception" / "cv4_warp_reference.json").read_text())
    y, x, c = np.mgrid[0:48, 0:64, 0:3]
    img = ((x * 37 + y * 91 + c * 53 + (x * y) % 17) % 256).astype(np.uint8)
    for case in ref["cases"]:
        cx, cy, w, h, rot = case["rect"]
        ow, oh = case["size"]
        ours = warp_crop(img, crop_matrix(cx, cy, w, h, rot, ow, oh), ow, oh, replicate=case["border"] == "replicate")
        expected = np.asarray(case["crop"], np.int16)
        diff = np.abs(ours.astype(np.int16) - expected)
        assert diff.max() <= 1 and (diff > 0).mean() < 0.01, case["rect"]

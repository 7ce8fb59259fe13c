"""The landmark route: MediaPipe's decoding steps, the crop and its inverse, fingers from joints, the fallback."""

from __future__ import annotations

import hashlib
import importlib
import zipfile

import cv2
import numpy as np
import pytest

from pipeline.errors import ModelMissing
from pipeline.mapper.build import ring_contact
from pipeline.vision import load_image, perceive
from pipeline.vision.landmarks import Landmarker, install, models
from pipeline.vision.landmarks.fingers import features
from pipeline.vision.landmarks.hand import contact, read_hand
from pipeline.vision.landmarks.landmarker import CROP_SIDE, Hand21, to_photo
from pipeline.vision.landmarks.palm import (ANCHORS, Palm, Region, decode, hand_region, iou, region_warp,
                                            unletterbox, weighted_nms)

perceive_module = importlib.import_module("pipeline.vision.perceive")  # the module, not the function it exports
landmarker_module = importlib.import_module("pipeline.vision.landmarks.landmarker")
perceive_fn = perceive
LM = Landmarker("full")
needs_models = pytest.mark.skipif(not LM.available, reason=f"landmark models not installed: {LM.why}")
BUNDLED = {"asl_0_o_ring.jpg": 0, "asl_1_point.jpg": 1, "asl_2_v.jpg": 2, "asl_5_open_palm.jpg": 5,
           "asl_9_ok.jpg": 3, "asl_9_ok_ring.jpg": 3, "indoor_1_point.jpg": 1, "indoor_3_brick_wall.jpg": 3,
           "indoor_4_tshirt.jpg": 4}


def test_anchor_grids_follow_the_strides():
    # 24 x 24 cells of 2 anchors at stride 8, then 12 x 12 cells of 6 (three layers of stride 16)
    assert ANCHORS.shape == (2016, 2)
    fine, coarse = ANCHORS[:1152], ANCHORS[1152:]
    assert np.allclose(np.unique(fine[:, 0]), (np.arange(24) + 0.5) / 24)
    assert np.allclose(np.unique(coarse[:, 1]), (np.arange(12) + 0.5) / 12)
    assert np.allclose(coarse[:6], coarse[0])  # six anchors share a coarse cell


def test_decode_adds_offsets_to_the_anchor_and_keeps_only_confident_boxes():
    raw = np.zeros((2016, 18))
    raw[1500, :4] = [9.6, -19.2, 38.4, 19.2]  # offsets and size in 192-pixel units
    raw[1500, 4:6] = [19.2, 0.0]  # the first keypoint 0.1 right of the anchor
    logits = np.full(2016, -5.0)
    logits[1500] = 0.0  # sigmoid 0.5: kept at the 0.5 threshold
    (p,) = decode(raw, logits)
    ax, ay = ANCHORS[1500]
    assert np.allclose(p.box, [ax + 0.05, ay - 0.1, 0.2, 0.1])
    assert np.allclose(p.keypoints[0], [ax + 0.1, ay]) and np.allclose(p.keypoints[1], [ax, ay])
    assert p.score == pytest.approx(0.5)
    logits[1500] = -0.01
    assert decode(raw, logits) == []


def test_weighted_nms_keeps_separate_hands_and_merges_a_cluster():
    rng = np.random.default_rng(3)
    k = np.zeros((7, 2))
    cluster = [Palm(np.array([0.3 + d, 0.3, 0.2, 0.2]), k, s) for d, s in zip(rng.uniform(-0.01, 0.01, 5),
                                                                            [0.9, 0.8, 0.7, 0.6, 0.55])]
    other = Palm(np.array([0.8, 0.8, 0.1, 0.1]), k, 0.65)
    out = weighted_nms(cluster + [other])
    assert [round(p.score, 2) for p in out] == [0.9, 0.65]
    w = np.array([p.score for p in cluster])
    assert out[0].box[0] == pytest.approx((w * [p.box[0] for p in cluster]).sum() / w.sum())
    assert iou(out[0].box, out[1].box) == 0.0


def test_letterbox_removal_maps_the_square_back_to_the_photo():
    # a 200 x 100 photo in a square: 0.25 of the side empty above and below
    p = unletterbox(Palm(np.array([0.5, 0.25, 0.5, 0.25]), np.full((7, 2), 0.75), 1.0), (0.0, 0.25))
    assert np.allclose(p.box, [0.5, 0.0, 0.5, 0.5]) and np.allclose(p.keypoints, [0.75, 1.0])


@pytest.mark.parametrize("direction, rotation", [((0, -1), 0.0), ((1, 0), np.pi / 2), ((0, 1), -np.pi),
                                                 ((-1, 0), -np.pi / 2)])
def test_hand_region_turns_the_hand_upright_and_moves_towards_the_fingers(direction, rotation):
    k = np.zeros((7, 2))
    k[0] = (0.5, 0.5)
    k[2] = (0.5 + 0.1 * direction[0], 0.5 + 0.1 * direction[1])
    r = hand_region(Palm(np.array([0.5, 0.5, 0.2, 0.2]), k, 0.9), (200, 200))
    assert r.rotation == pytest.approx(rotation)
    # moved half a box height (20 px) towards the fingers, squared and scaled 2.6
    assert (r.cx, r.cy) == pytest.approx((100 + 20 * direction[0], 100 + 20 * direction[1]))
    assert r.width == r.height == pytest.approx(104.0)


@pytest.mark.parametrize("rotation", [0.0, 0.7, -2.0, np.pi])
def test_crop_and_to_photo_are_inverse(rotation):
    r = Region(120.0, 80.0, 60.0, 60.0, rotation)
    m = region_warp(r, CROP_SIDE)
    pts = np.array([[100.0, 70.0], [140.0, 95.0], [120.0, 80.0]])
    in_crop = cv2.transform(pts[None], m)[0]
    back = to_photo(np.column_stack([in_crop, np.zeros(3)]), r)
    assert np.allclose(back[:, :2], pts, atol=1e-3)


def synthetic_hand(curl: float) -> np.ndarray:
    """21 landmarks of a flat hand pointing up whose four fingers curl by ``curl`` radians at each joint."""
    p = np.zeros((21, 3))
    bases = [(-30, -60), (-10, -70), (10, -68), (28, -60)]
    for f, (bx, by) in enumerate(bases):
        j = 5 + 4 * f
        p[j] = (bx, by, 0)
        d = np.array([0.0, -1.0])
        for k, length in enumerate((25, 18, 15)):
            ang = curl * (k + 1)
            step = np.array([d[0], d[1] * np.cos(ang)]) * length
            p[j + k + 1] = p[j + k] + (step[0], step[1], -length * np.sin(ang))
    p[1:5] = [(-30, -10, 0), (-50, -25, 0), (-65, -40, 0), (-78, -52, 0)]  # thumb out to the side
    return p


def test_joint_features_do_not_change_when_the_hand_is_turned_moved_or_scaled():
    p = synthetic_hand(0.4)
    t = np.radians(37)
    rot = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])
    q = 2.5 * p @ rot.T + (300, -40, 7)
    assert np.allclose(features(p), features(q), atol=1e-9)


@needs_models
def test_fitted_model_tells_an_open_hand_from_a_curled_one():
    def hand(points):
        return read_hand(Hand21(points, 1.0, 0.5, 1.0, Region(0, 0, 1, 1, 0)))
    assert hand(synthetic_hand(0.0)).count == 5
    assert hand(synthetic_hand(1.4)).out[1:].sum() == 0


def test_contact_needs_the_tips_within_the_stated_share_of_the_palm():
    p = synthetic_hand(0.0)
    assert contact(p) is None
    p[8, :2] = p[4, :2] + (5, 0)
    assert np.allclose(contact(p), p[4, :2] + (2.5, 0))


@needs_models
@pytest.mark.parametrize("name", sorted(BUNDLED))
def test_bundled_photos_are_counted_right_as_taken_and_turned(name):
    rgb = load_image(f"data/hands/{name}")
    for turn in (None, cv2.ROTATE_90_CLOCKWISE, cv2.ROTATE_180):
        img = rgb if turn is None else cv2.rotate(rgb, turn)
        hand = perceive_fn(img)
        assert hand.path == "landmarks"
        assert hand.finger_count == BUNDLED[name], (name, turn)
        assert hand.landmarks.shape == (21, 3)
        # the palm lies on the hand, and so does every fingertip (within a few pixels of the mask)
        cx, cy = np.round(hand.palm_center).astype(int)
        assert hand.mask[cy, cx] == 1
        dist = cv2.distanceTransform((1 - hand.mask).astype(np.uint8), cv2.DIST_L2, 3)
        for tip in hand.fingertips:
            assert dist[int(round(tip[1])), int(round(tip[0]))] <= 0.25 * hand.palm_radius


@needs_models
def test_ok_sign_gets_a_contact_point_and_the_mapper_closes_the_ring_there():
    hand = perceive_fn("data/hands/asl_9_ok.jpg")
    assert hand.preshape == "ok" and hand.contact is not None
    lm = hand.landmarks
    assert np.linalg.norm(hand.contact - (lm[4, :2] + lm[8, :2]) / 2) < 1e-6
    c, ring = ring_contact(hand, 2.0)
    assert np.allclose(c, hand.contact / 2.0) and ring is not None and len(ring) >= 7


def test_missing_models_fall_back_to_the_own_networks_or_say_so(tmp_path, monkeypatch):
    empty = Landmarker("full", folder=tmp_path)
    assert not empty.available and "make models" in empty.why
    monkeypatch.setattr(perceive_module, "default_landmarker", lambda: empty)
    hand = perceive_fn("data/hands/asl_5_open_palm.jpg")
    assert hand.path != "landmarks" and hand.finger_count == 5
    with pytest.raises(ModelMissing, match="make models"):
        perceive_fn("data/hands/asl_5_open_palm.jpg", segmenter="landmarks")


def test_an_altered_model_file_is_refused(tmp_path):
    (tmp_path / "hand_landmark_full.tflite").write_bytes(b"not the network")
    assert "sha256 differs" in models.problem("hand_landmark_full.tflite", tmp_path)
    with pytest.raises(FileNotFoundError, match="sha256"):
        models.load("hand_landmark_full.tflite", tmp_path)


def test_install_checks_every_file_and_writes_whole_files_only(tmp_path, monkeypatch):
    wheel = tmp_path / "mediapipe-0.10.21-fake.whl"
    contents = {name: f"bytes of {name}".encode() for name in models.FILES}
    with zipfile.ZipFile(wheel, "w") as z:
        for name, (member, _) in models.FILES.items():
            z.writestr(member, contents[name])
        z.writestr(models.LICENCE[0], "Apache License 2.0")
    dest = tmp_path / "models"
    assert install.main(["--dest", str(dest), "--wheel", str(wheel)]) == 2  # the real digests differ
    assert not list(dest.glob("*.tflite")) and not list(dest.glob(".*"))
    good = {n: (m, hashlib.sha256(contents[n]).hexdigest()) for n, (m, _) in models.FILES.items()}
    monkeypatch.setattr(models, "FILES", good)
    monkeypatch.setattr(install, "FILES", good)
    assert install.main(["--dest", str(dest), "--wheel", str(wheel)]) == 0
    assert sorted(p.name for p in dest.iterdir()) == sorted([*good, models.LICENCE[1]])
    assert all(models.problem(n, dest) is None for n in good)
    assert (dest / "hand_landmark_full.tflite").stat().st_mode & 0o777 == 0o644


def test_the_cli_says_in_one_line_when_the_models_are_missing(tmp_path, monkeypatch, capsys):
    from pipeline import cli

    monkeypatch.setenv("FLUIDHAND_MEDIAPIPE_DIR", str(tmp_path))  # an empty folder: no models
    monkeypatch.setattr(landmarker_module, "_DEFAULT", {})  # made anew, over that folder
    assert cli.main(["perceive", "data/hands/asl_5_open_palm.jpg", "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fluidhand: note: vision uses the project's own networks: missing")
    assert "make models" in err[0]
    assert cli.models_note("bench") is None

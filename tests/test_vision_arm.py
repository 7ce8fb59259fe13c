import cv2
import numpy as np
import pytest

from pipeline.vision import features


def _pointing(forearm_width: int, forearm_len: int = 110) -> np.ndarray:
    """A palm disc with one thin finger up and a forearm stub down, touching no border (a hand above a sleeve)."""
    m = np.zeros((360, 240), np.uint8)
    cv2.circle(m, (120, 170), 45, 1, -1)
    cv2.rectangle(m, (112, 40), (128, 170), 1, -1)  # the finger, 16 px wide, 130 px above the palm centre
    cv2.rectangle(m, (120 - forearm_width // 2, 170), (120 + forearm_width // 2, 170 + forearm_len), 1, -1)
    return m


def test_a_floating_photo_hand_has_its_arm_at_the_thick_end():
    m = _pointing(forearm_width=70)
    assert features.arm_entry(m) is None  # floating: no border to say where the arm is
    photo = features.palm(m, thick_arm=True)
    assert photo.arm[1] > 0.95  # down, to the forearm stub
    # the mass rule alone sees more mass below the palm than the finger above it, and points the arm up
    assert features.palm(m).arm[1] < -0.5
    hand, p = features.hand_and_palm(m, thick_arm=True)
    tips = features.fingertips(features.outer_contour(hand), p, mask=hand)
    assert len(tips) == 1 and tips[0].point[1] < 60  # the finger, not the stub's corners


def test_a_floating_hand_cut_at_the_wrist_has_its_arm_at_the_short_end():
    m = _pointing(forearm_width=70, forearm_len=0)  # no stub: the blob ends just past the palm
    assert features.palm(m, thick_arm=True).arm[1] > 0.95


@pytest.mark.parametrize("thick_arm", [True, False])
def test_a_round_floating_blob_keeps_the_mass_rule(thick_arm):
    m = np.zeros((200, 200), np.uint8)
    cv2.circle(m, (100, 100), 50, 1, -1)
    cv2.circle(m, (100, 150), 25, 1, -1)  # more mass below, not far enough to make a long axis decide
    assert features.palm(m, thick_arm=thick_arm).arm[1] < -0.9  # away from it: up

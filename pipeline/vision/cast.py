"""A photo's colour cast, and a cast beyond the training photos' own taken back to their typical one.

The networks of the learned path (:mod:`.detector`, :mod:`.masker`, :mod:`.counter`)
were trained on indoor photos whose white balance varies little, jittered by a
mild colour cast. Under a tungsten lamp or a fluorescent tube a camera that does
not correct its white balance gives casts far outside that, and the networks lose
the hand (on the training sessions, tungsten 87.5 % exact against 92.5 % as taken).
So the photo's cast is measured as two log ratios of its channel means (red over
green, blue over green); where either lies outside :data:`RED_GREEN` or
:data:`BLUE_GREEN` (the training sessions' casts, widened a little), the photo's
channels are scaled so that its cast becomes :data:`TYPICAL` (the middle of that
range). A photo inside the range is left as it is. The classical path needs none
of it: it fits its skin and background colour models to each photo.
"""

from __future__ import annotations

import cv2
import numpy as np

#: Log ratio of the mean red to the mean green a photo may have and be left as it is. The 8 training
#: sessions of ``hands-indoor`` (every 3rd photo) range over 0.00 .. 0.21, the Sign-Language-Digits
#: photos over 0.02 .. 0.08: all warm rooms. A grey wall in daylight is neutral (0, 0) and no cast to
#: correct, so the range goes a little beyond it. A tungsten cast (red x1.15, blue x0.7) puts the
#: training photos at 0.07 .. 0.32, a fluorescent one (red x0.9, green x1.05) at -0.15 .. 0.06.
RED_GREEN = (-0.08, 0.25)
#: ... and of the mean blue to the mean green: training sessions -0.14 .. 0.05, the digits -0.11 .. 0.00,
#: under tungsten -0.50 .. -0.31, under fluorescent light -0.18 .. 0.00. The warm side reaches further:
#: the generated cluttered rooms (``benchmarks/make_clutter.py``: walls and furniture of skin and wood
#: colours, no lamp) go down to -0.31, and a warm room is no warm lamp.
BLUE_GREEN = (-0.25, 0.12)
#: The cast a photo outside the range is given: the middle of the training sessions' casts, widened
#: (-0.02 .. 0.25, -0.16 .. 0.07). The range and this cast were chosen on the training sessions (200
#: photos, tungsten / fluorescent, exact) and the generated clutter (220 scenes, exact), not corrected
#: 87.5 / 90.0 % and 54.1 %: from -0.02 .. 0.25 and -0.16 .. 0.07, brought to the range's nearest edge
#: 90.0 / 92.5 %, to this cast 92.0 / 92.5 % and 51.8 % (54 of the 220 scenes changed); with the blue
#: side from -0.25, 92.0 / 92.5 % and 54.5 %; with the range as here 92.0 / 91.5 % and 55.0 %. The
#: photos as taken 92.5 %, and the painted-out rooms' "no hand" 90.0 %, before and after (README,
#: 18th session).
TYPICAL = (0.115, -0.045)


def colour_cast(rgb: np.ndarray) -> tuple[float, float]:
    """``(log(mean red / mean green), log(mean blue / mean green))`` of an RGB uint8 image (at 64x48).

    Examples
    --------
    >>> import numpy as np
    >>> grey = np.full((48, 64, 3), 120, np.uint8)
    >>> [round(v, 3) for v in colour_cast(grey)]
    [0.0, 0.0]
    >>> warm = grey * np.array([1.2, 1.0, 0.6])
    >>> [round(v, 2) for v in colour_cast(warm.astype(np.uint8))]   # log 1.2, log 0.6
    [0.18, -0.51]
    """
    small = cv2.resize(rgb, (64, 48), interpolation=cv2.INTER_AREA) if rgb.shape[:2] != (48, 64) else rgb
    m = small.reshape(-1, 3).astype(np.float64).mean(axis=0) + 1.0
    return float(np.log(m[0] / m[1])), float(np.log(m[2] / m[1]))


def neutralised(rgb: np.ndarray) -> np.ndarray:
    """``rgb`` (RGB uint8) with a cast outside :data:`RED_GREEN` / :data:`BLUE_GREEN` brought to :data:`TYPICAL`.

    The red and blue channels are scaled against the green one, and all three then by one factor
    that keeps the geometric mean of the gains at 1 (the brightness). A photo whose cast lies inside
    the range is returned as it is (the same array).

    Examples
    --------
    >>> import numpy as np
    >>> photo = np.full((48, 64, 3), (150, 130, 120), np.uint8)      # a usual indoor cast: kept
    >>> neutralised(photo) is photo
    True
    >>> tungsten = np.full((48, 64, 3), (200, 130, 70), np.uint8)
    >>> bool(np.abs(np.subtract(colour_cast(neutralised(tungsten)), TYPICAL)).max() < 0.01)   # now the typical cast
    True
    """
    rg, bg = colour_cast(rgb)
    if RED_GREEN[0] <= rg <= RED_GREEN[1] and BLUE_GREEN[0] <= bg <= BLUE_GREEN[1]:
        return rgb
    log_gain = np.array([TYPICAL[0] - rg, 0.0, TYPICAL[1] - bg])
    gain = np.exp(log_gain - log_gain.mean()).astype(np.float32)
    return np.clip(np.rint(rgb.astype(np.float32) * gain), 0, 255).astype(np.uint8)

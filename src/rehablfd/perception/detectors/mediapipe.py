"""MediaPipe Pose (BlazePose GHUM, 33 landmarks) as the offline default body detector.

mediapipe 0.10.21's legacy API (``mp.solutions.pose``) bundles the *full* landmark model
(``pose_landmark_full.tflite``, model_complexity=1) and the person detector inside the wheel, so
it runs offline; the lite and heavy models (complexity 0 / 2) would be downloaded and are not
used. In video mode (``static_image_mode=False``) the detector runs only when tracking is lost,
which is what makes it fast. The model finds **one** person; :class:`MediaPipePose` looks for a
second one at a low rate (the tracked one greyed out, a second, static-image instance) and lets
the caller move the tracker to the nearer one (see the class).
Citation: Bazarevsky et al., "BlazePose: On-device Real-time Body Pose tracking", CVPR-W 2020.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import MissingDependencyError, ParameterError
from rehablfd.perception.keypoints import BODY_KEYPOINTS, Person2D, body_index

#: canonical name -> MediaPipe Pose landmark index
MEDIAPIPE_INDEX: dict[str, int] = {
    "nose": 0,
    "left_shoulder": 11,
    "right_shoulder": 12,
    "left_elbow": 13,
    "right_elbow": 14,
    "left_wrist": 15,
    "right_wrist": 16,
    "left_hip": 23,
    "right_hip": 24,
}

#: when looking for a second person, the tracked one's landmark box is grown by this fraction of
#: its size on each side, plus MASK_PAD_PX [px], and filled with MASK_GREY
MASK_GROW = 0.10
MASK_PAD_PX = 8.0
MASK_GREY = 128
#: images given to the tracker when it is moved to another person (lose, then detect afresh)
RESEED_TRIES = 3
_TRUNK_ROWS = tuple(
    body_index(n) for n in ("left_shoulder", "right_shoulder", "left_hip", "right_hip")
)

INSTALL_HINT = "pip install -e '.[perception]' (mediapipe==0.10.21, which bundles its models)"


def import_mediapipe():  # type: ignore[no-untyped-def]
    """The mediapipe module, or a :class:`MissingDependencyError` saying how to install it."""
    try:
        import mediapipe as mp
    except ImportError as exc:
        raise MissingDependencyError(
            f"the MediaPipe backend needs mediapipe: {INSTALL_HINT}"
        ) from exc
    if not hasattr(mp, "solutions"):
        raise MissingDependencyError(
            f"mediapipe {getattr(mp, '__version__', '?')} has no legacy 'solutions' API with bundled "
            f"models; {INSTALL_HINT}"
        )
    return mp


class MediaPipePose:
    """Body keypoints from MediaPipe Pose, in video (tracking) mode by default; with
    ``static_image_mode`` every image is detected afresh (independent views).

    MediaPipe Pose finds **one** person. In video mode this class also looks for others, at a low
    rate: on the first image, every ``search_every``-th call after it, and whenever the tracker
    has just found its person again after losing it, it greys out the tracked person's box
    (all 33 landmarks, grown by :data:`MASK_GROW` and :data:`MASK_PAD_PX`) and runs a second,
    static-image Pose instance on the rest. :meth:`detect` then returns both (the tracked one
    first); the caller picks one (:func:`rehablfd.perception.observe._nearest_person`: the nearest
    trunk) and, when it is not the tracked one, calls :meth:`follow` so that the tracker moves over
    to it on the next image (that image is given to the tracker with the old person greyed out
    until it locks on the new one). Between searches only the tracked person is reported, so a
    second person is *seen* on the search images only. Limits: two people in view at most (a
    third is found only if the first two are greyed out, which is not tried); a second person
    mostly inside the tracked person's box (standing right behind them) is not found.
    """

    name = "mediapipe"

    def __init__(
        self,
        min_detection_confidence: float = 0.5,
        min_tracking_confidence: float = 0.5,
        static_image_mode: bool = False,
        search_every: int | None = None,
    ) -> None:
        """``search_every``: calls between searches for a second person (None: 15 in video
        mode, about once a second at the default 15 Hz body-model rate; 0: never, the default
        with ``static_image_mode``)."""
        if search_every is None:
            search_every = 0 if static_image_mode else 15
        if isinstance(search_every, bool) or not isinstance(search_every, int) or search_every < 0:
            raise ParameterError(
                f"search_every must be an integer >= 0 (0: never), got {search_every!r}"
            )
        self._mp = import_mediapipe()
        self._conf = (min_detection_confidence, min_tracking_confidence)
        self._pose = self._mp.solutions.pose.Pose(
            static_image_mode=static_image_mode,
            model_complexity=1,
            smooth_landmarks=False,  # we smooth offline, without lag
            enable_segmentation=False,
            min_detection_confidence=min_detection_confidence,
            min_tracking_confidence=min_tracking_confidence,
        )
        self._search_pose: Any = None  # the static-image instance, made on the first search
        self._search_every = search_every
        self._calls = 0
        self._had_person = False
        self._last: list[tuple[Person2D, tuple[int, int, int, int]]] = []
        self._follow: tuple[Person2D, tuple[int, int, int, int]] | None = None
        self._idx = np.array([MEDIAPIPE_INDEX[n] for n in BODY_KEYPOINTS])

    def _read(
        self, res: object, w: int, h: int
    ) -> tuple[Person2D, tuple[int, int, int, int]] | None:
        """The person of a Pose result and the grown box of all its landmarks (x0, y0, x1, y1) [px]."""
        if res.pose_landmarks is None:  # type: ignore[attr-defined]
            return None
        lm = res.pose_landmarks.landmark  # type: ignore[attr-defined]
        uv = np.array([[lm[i].x * w, lm[i].y * h] for i in self._idx])
        conf = np.array([lm[i].visibility for i in self._idx])
        everything = np.array([[p.x * w, p.y * h] for p in lm])
        lo, hi = everything.min(axis=0), everything.max(axis=0)
        grow = MASK_GROW * (hi - lo) + MASK_PAD_PX
        x0, y0 = np.floor(np.maximum(lo - grow, 0.0)).astype(int)
        x1, y1 = np.ceil(np.minimum(hi + grow, (w, h))).astype(int)
        return Person2D(uv=uv, confidence=conf, score=float(np.mean(conf))), (
            int(x0),
            int(y0),
            int(x1),
            int(y1),
        )

    @staticmethod
    def _masked(color: NDArray[np.uint8], box: tuple[int, int, int, int]) -> NDArray[np.uint8]:
        out = color.copy()
        x0, y0, x1, y1 = box
        out[y0:y1, x0:x1] = MASK_GREY
        return out

    @staticmethod
    def _centre(person: Person2D) -> NDArray[np.float64]:
        return np.asarray(np.mean(person.uv[list(_TRUNK_ROWS)], axis=0))

    def _inside(self, person: Person2D, box: tuple[int, int, int, int]) -> bool:
        u, v = self._centre(person)
        return bool(box[0] <= u <= box[2] and box[1] <= v <= box[3])

    def _search(
        self, color: NDArray[np.uint8], box: tuple[int, int, int, int]
    ) -> tuple[Person2D, tuple[int, int, int, int]] | None:
        """Another person than the one in ``box``, or None."""
        if self._search_pose is None:
            self._search_pose = self._mp.solutions.pose.Pose(
                static_image_mode=True,
                model_complexity=1,
                smooth_landmarks=False,
                enable_segmentation=False,
                min_detection_confidence=self._conf[0],
                min_tracking_confidence=self._conf[1],
            )
        h, w = color.shape[:2]
        found = self._read(self._search_pose.process(self._masked(color, box)), w, h)
        if found is None or self._inside(
            found[0], box
        ):  # a limb of the tracked person sticking out
            return None
        return found

    def _reseed(
        self, color: NDArray[np.uint8]
    ) -> tuple[Person2D, tuple[int, int, int, int]] | None:
        """Make the tracker drop its person (greyed out) and lock on the one to follow."""
        old_box = self._last[0][1]
        self._follow = None
        h, w = color.shape[:2]
        masked = self._masked(color, old_box)
        for _ in range(
            RESEED_TRIES
        ):  # the first call loses the old person, the next detects afresh
            got = self._read(self._pose.process(masked), w, h)
            if got is not None and not self._inside(got[0], old_box):
                return got
        # the tracker found no one else: report the search's person from this image
        return self._search(color, old_box)

    def follow(self, person: Person2D) -> None:
        """Track ``person`` (one of the last :meth:`detect`'s people) from the next image on."""
        if self._last and person is self._last[0][0]:
            return  # already tracked
        match = [(p, b) for p, b in self._last[1:] if p is person]
        if not match:
            raise ParameterError(
                "MediaPipePose.follow: that person was not among the last detect()'s people"
            )
        self._follow = match[0]

    def detect(self, color: NDArray[np.uint8]) -> list[Person2D]:
        h, w = color.shape[:2]
        img = np.ascontiguousarray(color)
        if self._follow is not None and self._last:
            tracked = self._reseed(img)
            searched = True  # the person just left is not looked for again on this image
        else:
            tracked = self._read(self._pose.process(img), w, h)
            searched = False
        due = self._search_every > 0 and (
            self._calls % self._search_every == 0 or not self._had_person
        )
        found = [tracked] if tracked is not None else []
        if tracked is not None and due and not searched:
            other = self._search(img, tracked[1])
            if other is not None:
                found.append(other)
        self._calls += 1
        self._had_person = tracked is not None
        self._last = found
        return [p for p, _ in found]

    def close(self) -> None:
        self._pose.close()
        if self._search_pose is not None:
            self._search_pose.close()

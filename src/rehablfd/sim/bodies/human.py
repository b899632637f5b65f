"""A human-looking synthetic person: the ``anny`` parametric body (MakeHuman mesh), posed by the skeleton.

``anny`` (PyPI, Apache-2.0 code, CC0 MakeHuman assets shipped inside the wheel, PyTorch) gives,
for a phenotype (sex, age, height, weight, muscle), the rest-pose mesh (13 718 vertices, 27 420
triangles), its rig's bone heads and its skinning weights. Nothing is downloaded: the only
network access in ``anny`` is for the non-commercial SMPL conversion data, which is never used here.
``anny`` builds a cache of its blendshapes in ``~/.cache/anny`` on its first use (minutes, once;
scripts/setup.sh does it at install time).

Posing. The body is *not* posed through anny's own pose parameters: its rest-pose joints define a
:class:`~rehablfd.sim.bodies.skeleton.BodyShape` (shoulders = ``upperarm01`` heads,
elbows = ``lowerarm01``, wrists = ``wrist``, hips = ``upperleg01``, index / pinky MCP =
``finger2-1`` / ``finger5-1``), the arms are posed by
:func:`~rehablfd.sim.bodies.skeleton.arm_points` exactly as for the capsule body, and
the mesh follows by linear blend skinning with anny's weights, each arm segment carried by the
rigid motion that takes its rest frame onto the skeleton's: upper arm (axis shoulder -> elbow,
flexion plane), forearm (axis elbow -> wrist, thumb-side direction; the two forearm twist bones
take 1/4 and 3/4 of the pronation), hand and fingers (the forearm frame, fully pronated). So the
skeleton's joint centres are the posed mesh's joint centres to float precision, and the ground
truth stays exact. The rest-pose hand is first turned about the wrist (a few degrees of wrist
flexion / deviation) so that its index and pinky MCP heads lie in the forearm's (f, n) plane, as the
skeleton's knuckles do.

Clothes are colour regions of the one body surface (a T-shirt with short sleeves, trousers,
shoes, hair on the scalp), not cloth geometry: the silhouette is the body's.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rehablfd.errors import MissingDependencyError, ParameterError
from rehablfd.patients.arm_model import humerus_rotation
from rehablfd.sim.bodies.humanoid import Palette
from rehablfd.sim.bodies.skeleton import (
    ArmAngles,
    BodyShape,
    rot_axis,
    rot_x,
    rot_y,
    rot_z,
)

Array = NDArray[np.float64]

#: colour regions of the body surface, in this order (one MuJoCo mesh each)
REGIONS: tuple[str, ...] = ("skin", "shirt", "trousers", "shoes", "hair")
#: fraction of the forearm pronation taken by anny's proximal / distal forearm twist bones
_TWIST = {"lowerarm01": 0.25, "lowerarm02": 0.75}
#: share of the humerus rotation given to the ``shoulder01`` bone (softens the deltoid's skinning)
_SHOULDER_SHARE = 0.35


@dataclass(frozen=True)
class Phenotype:
    """Who the synthetic person is.

    Attributes:
        height_m: stature, floor to the top of the head [m], 1.50-1.95.
        sex: in [0, 1]: 0 female, 1 male (anny's ``gender`` is ``1 - sex``: 0 is its male).
        weight, muscle: anny's build parameters in [0, 1] (0.5 = average).
        age: anny's age parameter in [0.5, 1] (0.5 = young adult, 1 = old).
        palette: skin, shirt, trousers, hair and shoe colours.
    """

    height_m: float = 1.75
    sex: float = 1.0
    weight: float = 0.5
    muscle: float = 0.5
    age: float = 0.6
    palette: Palette = field(default_factory=Palette)

    def __post_init__(self) -> None:
        if not 1.50 <= self.height_m <= 1.95:
            raise ParameterError(
                f"phenotype height_m must be in [1.50, 1.95] m, got {self.height_m}"
            )
        for name in ("sex", "weight", "muscle"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ParameterError(f"phenotype {name} must be in [0, 1], got {v}")
        if not 0.5 <= self.age <= 1.0:
            raise ParameterError(f"phenotype age must be in [0.5, 1] (adults), got {self.age}")


#: named phenotypes of the measurements (docs/perception.md)
PHENOTYPES: dict[str, Phenotype] = {
    "male_177": Phenotype(height_m=1.77, sex=1.0, weight=0.5, muscle=0.5),
    "female_164": Phenotype(
        height_m=1.64,
        sex=0.0,
        weight=0.45,
        muscle=0.4,
        palette=Palette(
            skin=(0.62, 0.45, 0.34, 1.0),
            shirt=(0.62, 0.20, 0.18, 1.0),
            trousers=(0.30, 0.26, 0.20, 1.0),
            hair=(0.08, 0.06, 0.05, 1.0),
        ),
    ),
    "male_192_heavy": Phenotype(
        height_m=1.92,
        sex=1.0,
        weight=0.8,
        muscle=0.6,
        palette=Palette(
            skin=(0.93, 0.78, 0.68, 1.0),
            shirt=(0.25, 0.45, 0.30, 1.0),
            trousers=(0.15, 0.18, 0.30, 1.0),
            hair=(0.45, 0.32, 0.18, 1.0),
        ),
    ),
    "female_152": Phenotype(
        height_m=1.52,
        sex=0.0,
        weight=0.6,
        muscle=0.5,
        age=0.8,
        palette=Palette(
            skin=(0.45, 0.30, 0.22, 1.0),
            shirt=(0.85, 0.80, 0.70, 1.0),
            trousers=(0.12, 0.12, 0.12, 1.0),
            hair=(0.55, 0.55, 0.55, 1.0),
        ),
    ),
}


def parse_phenotype(name: str) -> Phenotype:
    """The phenotype named ``name`` (a key of :data:`PHENOTYPES`)."""
    if name not in PHENOTYPES:
        raise ParameterError(f"unknown phenotype {name!r}; expected one of {', '.join(PHENOTYPES)}")
    return PHENOTYPES[name]


@functools.lru_cache(maxsize=1)
def _anny_model() -> tuple[Any, Any]:
    try:
        import anny
        import torch  # noqa: F401 - anny's backend
    except ImportError as exc:
        raise MissingDependencyError(
            f"the human body needs anny and torch: pip install 'rehab-lfd[human]' ({exc})"
        ) from None
    model = anny.Anny()
    kp = anny.KeypointsRegressor.coco(model)
    return model, kp


def _frame(a: Array, b: Array) -> Array:
    """Right-handed rotation with first column ``unit(a)`` and second ``unit(b made normal to a)``."""
    x = a / np.linalg.norm(a)
    y = b - np.dot(b, x) * x
    y /= np.linalg.norm(y)
    return np.column_stack((x, y, np.cross(x, y)))


def _slerp_identity(r: Array, s: float) -> Array:
    """The rotation ``s`` of the way from the identity to ``r``."""
    c = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    ang = float(np.arccos(c))
    if ang < 1e-9:
        return np.eye(3)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    nrm = np.linalg.norm(axis)
    if nrm < 1e-9:  # 180 deg: any axis of the symmetric part
        w, v = np.linalg.eigh(r + np.eye(3))
        axis = v[:, np.argmax(w)]
    else:
        axis = axis / nrm
    return rot_axis(axis, s * ang)


@dataclass(frozen=True)
class HumanBody:
    """One phenotype's rest mesh in the person frame, its segment weights and colour regions."""

    phenotype: Phenotype
    shape: BodyShape
    rest_vertices: Array  # (V, 3), person frame, arms as in the corrected rest pose
    faces: NDArray[np.int64]  # (F, 3)
    #: (V, S) skinning weight of each vertex on each segment of :attr:`segments`
    weights: Array
    segments: tuple[str, ...]
    #: rest frames (3x3) and origins of each arm segment, person frame
    rest_frames: dict[str, tuple[Array, Array]]
    #: region index of each face (into :data:`REGIONS`)
    face_region: NDArray[np.int64]
    #: (23, V) COCO surface keypoint regressor of anny (rows sum to 1)
    coco_weights: Array
    coco_labels: tuple[str, ...]
    #: rest-pose rig joints of each arm (``<side>_<shoulder|elbow|wrist|index_mcp|pinky_mcp>``)
    rest_joints: dict[str, Array] = field(default_factory=dict)

    @functools.cached_property
    def _carried(self) -> list[NDArray[np.int64]]:
        """Indices of the vertices with a non-zero weight on each segment."""
        return [np.flatnonzero(self.weights[:, j] > 0.0) for j in range(self.weights.shape[1])]

    @functools.cached_property
    def region_faces(self) -> list[tuple[NDArray[np.int64], NDArray[np.int64]]]:
        """Per region of :data:`REGIONS`: the vertices it uses and its faces indexing them."""
        out = []
        for r in range(len(REGIONS)):
            used, local = np.unique(self.faces[self.face_region == r], return_inverse=True)
            out.append((used, local.reshape(-1, 3)))
        return out

    def pose(self, right: ArmAngles, left: ArmAngles) -> tuple[Array, dict[str, Array]]:
        """Skinned vertices (V, 3) in the person frame and the surface COCO keypoints for the angles."""
        transforms = [(np.eye(3), np.zeros(3))]
        for side, angles in (("right", right), ("left", left)):
            transforms += self._arm_transforms(side, angles)
        # sum_j w_j (R_j v + t_j) = v + sum_j w_j ((R_j - I) v + t_j): the trunk (j = 0) is the
        # identity, so only the vertices an arm segment carries are visited
        verts = self.rest_vertices.copy()
        for j, (r, t) in enumerate(transforms[1:], start=1):
            idx = self._carried[j]
            v = self.rest_vertices[idx]
            verts[idx] += self.weights[idx, j : j + 1] * (v @ (r - np.eye(3)).T + t)
        kps = self.coco_weights @ verts
        return verts, dict(zip(self.coco_labels, kps, strict=True))

    def rig_joints(self, side: str, angles: ArmAngles) -> dict[str, Array]:
        """The rig's joints of arm ``side`` carried by the same segment motions as the mesh:
        the skeleton's joint centres, if the posing is right (the tests check it)."""
        tr = dict(zip(_ARM_SEGMENTS, self._arm_transforms(side, angles), strict=True))
        carry = {
            "shoulder": "upper",
            "elbow": "upper",
            "wrist": "fore2",
            "index_mcp": "hand",
            "pinky_mcp": "hand",
        }
        return {
            j: tr[seg][0] @ self.rest_joints[f"{side}_{j}"] + tr[seg][1] for j, seg in carry.items()
        }

    def _arm_transforms(self, side: str, angles: ArmAngles) -> list[tuple[Array, Array]]:
        from rehablfd.sim.bodies.skeleton import arm_points

        pts = arm_points(self.shape, angles, side)
        e = angles.elbow_flexion
        if angles.humerus_deg is not None:
            r_h = humerus_rotation(*angles.humerus_deg)
        else:
            r_h = (
                rot_y(-angles.shoulder_abduction)
                @ rot_x(angles.shoulder_flexion)
                @ rot_z(-angles.shoulder_rotation)
            )
        # vectors of the right-arm computation, then mirrored for a left arm (as skeleton.py does)
        mirror = np.array([1.0, 1.0, 1.0]) if side == "right" else np.array([-1.0, 1.0, 1.0])
        u = (r_h @ np.array([0.0, 0.0, -1.0])) * mirror
        flex_dir = (r_h @ np.array([0.0, 1.0, 0.0])) * mirror
        f_right = r_h @ np.array([0.0, np.sin(e), -np.cos(e)])
        n0_right = r_h @ np.array([0.0, np.cos(e), np.sin(e)])
        out = []

        def rigid(seg: str, target: Array, origin: Array) -> tuple[Array, Array]:
            f_rest, o_rest = self.rest_frames[f"{side}_{seg}"]
            r = target @ f_rest.T
            return r, origin - r @ o_rest

        r_up, t_up = rigid("upper", _frame(u, flex_dir), pts.shoulder)
        r_sh = _slerp_identity(r_up, _SHOULDER_SHARE)
        s_rest = self.rest_frames[f"{side}_upper"][1]
        out.append((r_sh, pts.shoulder - r_sh @ s_rest))
        out.append((r_up, t_up))
        for bone in ("lowerarm01", "lowerarm02"):
            n = (rot_axis(-f_right, _TWIST[bone] * angles.forearm_pronation) @ n0_right) * mirror
            out.append(rigid("fore", _frame(pts.hand_x, n), pts.elbow))
        out.append(rigid("hand", _frame(pts.hand_x, pts.hand_y), pts.wrist))
        return out


_ARM_SEGMENTS = ("shoulder", "upper", "fore1", "fore2", "hand")


def _segment_of(label: str) -> str:
    """Segment ('body' or '<side>_<segment>') carrying anny bone ``label``."""
    if label.endswith((".R", ".L")):
        side = "right" if label.endswith(".R") else "left"
        base = label[:-2]
        if base == "shoulder01":
            return f"{side}_shoulder"
        if base.startswith("upperarm"):
            return f"{side}_upper"
        if base == "lowerarm01":
            return f"{side}_fore1"
        if base == "lowerarm02":
            return f"{side}_fore2"
        if base == "wrist" or base.startswith(("finger", "metacarpal")):
            return f"{side}_hand"
    return "body"


def _stature(model: Any, pheno: Phenotype, height_param: float) -> float:
    import torch

    coeffs = {
        "gender": 1.0 - pheno.sex,
        "age": pheno.age,
        "muscle": pheno.muscle,
        "weight": pheno.weight,
        "height": height_param,
        "proportions": 0.5,
    }
    with torch.no_grad():
        out = model(phenotype_kwargs=coeffs)
    v = out["rest_vertices"][0].numpy().astype(np.float64)
    return float(v[:, 2].max() - v[:, 2].min())


@functools.lru_cache(maxsize=8)
def human_body(pheno: Phenotype) -> HumanBody:
    """The rest body of ``pheno`` in the person frame, with its :class:`BodyShape`: anny's mesh
    at the stature ``pheno.height_m`` (to 0.5 mm before the < 3° pitch that puts shoulders and
    hips in one frontal plane; within 5 mm after it)."""
    import torch

    model, kp = _anny_model()
    # regula falsi on anny's height parameter (stature grows monotonically with it), to 0.5 mm
    lo, hi = 0.0, 1.0
    s_lo, s_hi = _stature(model, pheno, lo), _stature(model, pheno, hi)
    if not s_lo <= pheno.height_m <= s_hi:
        raise ParameterError(
            f"anny cannot make a {pheno.height_m} m person with this phenotype "
            f"({s_lo:.2f}-{s_hi:.2f} m)"
        )
    param = lo
    for _ in range(30):
        param = lo + (hi - lo) * (pheno.height_m - s_lo) / (s_hi - s_lo)
        s_mid = _stature(model, pheno, param)
        if abs(s_mid - pheno.height_m) < 5e-4:
            break
        if s_mid < pheno.height_m:
            lo, s_lo = param, s_mid
        else:
            hi, s_hi = param, s_mid
    coeffs = {
        "gender": 1.0 - pheno.sex,
        "age": pheno.age,
        "muscle": pheno.muscle,
        "weight": pheno.weight,
        "height": param,
        "proportions": 0.5,
    }
    with torch.no_grad():
        out = model(phenotype_kwargs=coeffs)
    verts = out["rest_vertices"][0].numpy().astype(np.float64)
    heads = out["rest_bone_heads"][0].numpy().astype(np.float64)
    labels = list(model.bone_labels)
    # anny: x to the person's left, y backward, z up -> person frame: turn 180 deg about z
    flip = np.diag([-1.0, -1.0, 1.0])
    verts, heads = verts @ flip, heads @ flip
    hb = {name: heads[i] for i, name in enumerate(labels)}
    # pitch the body about x so that shoulders and hips lie in the plane y = 0 (skeleton.py)
    s_mid = (hb["upperarm01.R"] + hb["upperarm01.L"]) / 2.0
    h_mid = (hb["upperleg01.R"] + hb["upperleg01.L"]) / 2.0
    d = s_mid - h_mid
    pitch = rot_x(np.arctan2(d[1], d[2]))
    floor = np.array([0.0, 0.0, 0.0])
    verts, heads = verts @ pitch.T, heads @ pitch.T
    hb = {name: heads[i] for i, name in enumerate(labels)}
    h_mid = (hb["upperleg01.R"] + hb["upperleg01.L"]) / 2.0
    floor = np.array([h_mid[0], h_mid[1], verts[:, 2].min()])
    verts, heads = verts - floor, heads - floor
    hb = {name: heads[i] for i, name in enumerate(labels)}

    vw = model.vertex_bone_weights.numpy().astype(np.float64)
    vi = model.vertex_bone_indices.numpy()
    segments = ("body",) + tuple(f"{s}_{g}" for s in ("right", "left") for g in _ARM_SEGMENTS)
    seg_of_bone = np.array([segments.index(_segment_of(b)) for b in labels])
    weights = np.zeros((verts.shape[0], len(segments)))
    np.add.at(
        weights,
        (np.repeat(np.arange(verts.shape[0]), vw.shape[1]), seg_of_bone[vi].ravel()),
        vw.ravel(),
    )
    weights /= weights.sum(axis=1, keepdims=True)

    rest_frames: dict[str, tuple[Array, Array]] = {}
    rest_joints: dict[str, Array] = {}
    arm_pts = {}
    for side, tag in (("right", "R"), ("left", "L")):
        s, e, w = hb[f"upperarm01.{tag}"], hb[f"lowerarm01.{tag}"], hb[f"wrist.{tag}"]
        i, p = hb[f"finger2-1.{tag}"], hb[f"finger5-1.{tag}"]
        f_r = (w - e) / np.linalg.norm(w - e)
        # turn the rest hand about the wrist so that both MCP heads lie in the (f, n) plane
        normal = np.cross(i - w, p - w)
        normal /= np.linalg.norm(normal)
        z_r = np.cross(f_r, (i - p) - np.dot(i - p, f_r) * f_r)
        z_r /= np.linalg.norm(z_r)
        if np.dot(normal, z_r) < 0:
            normal = -normal
        axis = np.cross(normal, z_r)
        sin_a = np.linalg.norm(axis)
        corr = (
            np.eye(3)
            if sin_a < 1e-9
            else rot_axis(axis / sin_a, float(np.arctan2(sin_a, np.dot(normal, z_r))))
        )
        hand_w = weights[:, segments.index(f"{side}_hand")][:, None]
        verts = verts + hand_w * ((verts - w) @ corr.T + w - verts)
        i, p = corr @ (i - w) + w, corr @ (p - w) + w
        n_r = (i - p) - np.dot(i - p, f_r) * f_r
        n_r /= np.linalg.norm(n_r)
        # the mirror image of a left arm is computed as a right arm (skeleton.py); the frames
        # below are taken in the true (unmirrored) coordinates, as the targets of pose() are
        flex_r = f_r - np.dot(f_r, (e - s) / np.linalg.norm(e - s)) * (e - s) / np.linalg.norm(
            e - s
        )
        rest_frames[f"{side}_upper"] = (_frame(e - s, flex_r), s)
        rest_frames[f"{side}_fore"] = (_frame(f_r, n_r), e)
        rest_frames[f"{side}_hand"] = (_frame(f_r, n_r), w)
        arm_pts[side] = (s, e, w, i, p, f_r, n_r)
        rest_joints.update(
            {
                f"{side}_shoulder": s,
                f"{side}_elbow": e,
                f"{side}_wrist": w,
                f"{side}_index_mcp": i,
                f"{side}_pinky_mcp": p,
            }
        )

    s, e, w, i, p, f_r, n_r = arm_pts["right"]
    upper, fore = float(np.linalg.norm(e - s)), float(np.linalg.norm(w - e))
    knee = (hb["lowerleg01.R"][2] + hb["lowerleg01.L"][2]) / 2.0
    ankle = (hb["foot.R"][2] + hb["foot.L"][2]) / 2.0
    hip = (hb["upperleg01.R"] + hb["upperleg01.L"]) / 2.0
    shape = BodyShape(
        limb_length=upper + fore,
        upper_arm_fraction=upper / (upper + fore),
        shoulder_half_width=float((hb["upperarm01.R"][0] - hb["upperarm01.L"][0]) / 2.0),
        hip_half_width=float((hb["upperleg01.R"][0] - hb["upperleg01.L"][0]) / 2.0),
        hip_height=float(hip[2]),
        trunk_length=float(s[2] - hip[2]),
        thigh_length=float(hip[2] - knee),
        shank_length=float(knee - ankle),
        index_mcp_offset=(float(np.dot(i - w, f_r)), float(np.dot(i - w, n_r))),
        pinky_mcp_offset=(float(np.dot(p - w, f_r)), float(np.dot(p - w, n_r))),
        hand_scale=float(np.linalg.norm(i - w) / 0.094),
    )
    faces = model.faces.numpy().astype(np.int64)
    face_region = _face_regions(verts, faces, weights, segments, shape, hb)
    dense = np.zeros((len(kp.labels), verts.shape[0]))
    if getattr(kp, "is_sparse", False):
        np.add.at(
            dense,
            (
                np.repeat(np.arange(len(kp.labels)), kp.regression_indices.shape[1]),
                kp.regression_indices.numpy().ravel(),
            ),
            kp.regression_weights.numpy().ravel(),
        )
    else:
        dense = kp.regression_weights.numpy().astype(np.float64)
    return HumanBody(
        pheno,
        shape,
        verts,
        faces,
        weights,
        segments,
        rest_frames,
        face_region,
        dense,
        tuple(kp.labels),
        rest_joints,
    )


def _face_regions(
    verts: Array,
    faces: NDArray[np.int64],
    weights: Array,
    segments: tuple[str, ...],
    shape: BodyShape,
    hb: dict[str, Array],
) -> NDArray[np.int64]:
    """Colour region of every face from its rest-pose centroid and segments."""
    c = verts[faces].mean(axis=1)
    seg = np.argmax(weights[faces].mean(axis=1), axis=1)
    names = np.array(segments)[seg]
    region = np.zeros(len(faces), dtype=np.int64)
    neck_z = (hb["neck01"][2] + hb["neck02"][2]) / 2.0
    hip_z = shape.hip_height
    is_arm = np.char.find(names.astype(str), "_") >= 0
    is_hand_or_fore = np.isin(
        names, [f"{s}_{g}" for s in ("right", "left") for g in ("fore1", "fore2", "hand")]
    )
    # short sleeve: the arm surface up to 40 % of the way from the shoulder to the elbow
    sleeve = np.zeros(len(faces), dtype=bool)
    for side, tag in (("right", "R"), ("left", "L")):
        s, e = hb[f"upperarm01.{tag}"], hb[f"lowerarm01.{tag}"]
        ax = (e - s) / np.linalg.norm(e - s)
        along = (c - s) @ ax
        sleeve |= (
            np.char.startswith(names.astype(str), side)
            & ~is_hand_or_fore
            & (along < 0.4 * np.linalg.norm(e - s))
        )
    shirt = ((c[:, 2] < neck_z - 0.02) & (c[:, 2] > hip_z - 0.02) & ~is_arm) | sleeve
    region[shirt] = 1
    region[(c[:, 2] <= hip_z - 0.02) & ~is_arm] = 2
    region[c[:, 2] < 0.07] = 3
    eye_z = (hb["eye.R"][2] + hb["eye.L"][2]) / 2.0
    head_y = hb["head"][1]
    hair = (c[:, 2] > eye_z + 0.035) | ((c[:, 2] > eye_z - 0.05) & (c[:, 1] < head_y - 0.035))
    region[hair & (c[:, 2] > neck_z + 0.02) & ~is_arm] = 4
    return region

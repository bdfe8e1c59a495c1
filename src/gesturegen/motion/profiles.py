"""Built-in target rigs: full humanoid skeletons in the naming and rest pose of common conventions.

Every profile is built from one humanoid body (:func:`humanoid_points`: a 1.76 m adult,
hips at 0.96 m, upper arm 0.28 m, forearm 0.25 m, in a T-pose) laid out in that
convention's joints, units, axes and rest pose. These are plausible proportions, not any
product's exact rig: what retargeting needs from a profile is its names, hierarchy, axes
and the directions of its bones at rest (docs/design.md, "Retargeting", lists what each
profile assumes).

=================  ==========================================================================
``mixamo``          Mixamo: ``mixamorig:Hips`` ... ``mixamorig:LeftHandPinky4``, 65 joints,
                    centimetres, Y up, facing +Z, T-pose, every rest rotation the identity.
``mixamo-plain``    The same without the ``mixamorig:`` prefix.
``vrm``             VRM 1.0 humanoid bones (``hips``, ``upperChest``, ``leftUpperArm``,
                    ``leftLittleDistal`` ...), 54 joints, metres, Y up, facing +Z, T-pose,
                    identity rest rotations (VRM 1.0 normalised bones).
``unreal``          Unreal Engine 5 Manny: ``root``, ``pelvis``, ``spine_01``-``05``,
                    ``clavicle_l``, ``upperarm_l``, twist bones, metacarpals, ``ik_*`` bones;
                    centimetres, Z up, facing -Y in this right-handed file (``_l`` bones at
                    +X), arms 45 degrees down (A-pose), each bone along its local X axis (the
                    right side's along -X), so rest rotations are not the identity.
``cmu``             The CMU mocap skeleton as MotionBuilder-friendly BVH conversions name it
                    (``Hips``, ``LHipJoint``, ``LowerBack``, ``Spine``, ``Spine1``, ``Neck1``,
                    ``LeftShoulder`` the clavicle, ``LeftFingerBase``, ``LThumb``), 31 joints,
                    centimetres, Y up, facing +Z, T-pose.
``smplx``           SMPL-X's 55 joints (``gesturegen.motion.smplx``): centimetres, Y up,
                    facing +Z, its T-pose (every rotation zero), the SMPL neutral template's
                    bone offsets.
=================  ==========================================================================
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..errors import RetargetError
from . import smplx
from .rig import Rig, axis_vector, body_frame
from .types import Skeleton

SIDES = {"left": 1.0, "right": -1.0}
FINGERS = ("thumb", "index", "middle", "ring", "pinky")


# ---------------------------------------------------------------------------------------- the body
def humanoid_points(*, arm_down_deg: float = 0.0) -> dict[str, np.ndarray]:
    """Landmarks of the humanoid every profile is built from, in the body frame, metres.

    Body frame: X the character's left, Y up, Z forward; the floor at Y = 0. Keys are
    ``spine:<s>`` for s in [0, 1] (hips to the base of the neck) is not stored but made by
    :func:`spine_point`; here are the named points, the left side's as ``left.*`` and the
    right's mirrored as ``right.*``.

    Parameters
    ----------
    arm_down_deg : float, degrees
        0 for a T-pose (arms along X, palms down); 45 lowers both arms about the shoulder
        by 45 degrees (an A-pose).
    """
    p: dict[str, np.ndarray] = {
        "neck_base": np.array([0.0, 1.470, 0.000]),
        "head": np.array([0.0, 1.580, 0.015]),
        "head_top": np.array([0.0, 1.760, 0.020]),
    }
    left = {
        "clavicle": (0.025, 1.415, 0.030),
        "shoulder": (0.175, 1.425, -0.015),
        "elbow": (0.455, 1.425, -0.025),
        "wrist": (0.705, 1.425, -0.015),
        "hip": (0.090, 0.915, 0.000),
        "knee": (0.095, 0.505, 0.015),
        "ankle": (0.098, 0.085, -0.025),
        "ball": (0.100, 0.015, 0.115),
        "toe": (0.100, 0.012, 0.195),
        "eye": (0.032, 1.655, 0.085),
    }
    hand = {}
    # Fingers from the wrist, palm down: metacarpal base, knuckle, then phalanges along +X.
    for finger, cmc, mcp, lengths in (
            ("index", (0.012, 0.0, 0.012), (0.095, 0.000, 0.028), (0.042, 0.025, 0.021)),
            ("middle", (0.012, 0.0, 0.004), (0.098, 0.002, 0.008), (0.046, 0.029, 0.023)),
            ("ring", (0.012, 0.0, -0.006), (0.092, 0.000, -0.011), (0.043, 0.027, 0.022)),
            ("pinky", (0.012, -0.002, -0.015), (0.083, -0.003, -0.029), (0.034, 0.020, 0.019))):
        hand[f"{finger}.meta"] = np.array(cmc)
        at = np.array(mcp)
        for seg, length in zip(("prox", "inter", "dist", "tip"), (0.0, *lengths)):
            at = at + np.array([length, 0.0, 0.0])
            hand[f"{finger}.{seg}"] = at.copy()
    at = np.array([0.020, -0.012, 0.024])
    hand["thumb.meta"] = at.copy()
    for seg, length, d in (("prox", 0.045, (0.60, -0.15, 0.79)), ("dist", 0.032, (0.75, -0.10, 0.65)),
                           ("tip", 0.027, (0.80, -0.10, 0.60))):
        at = at + length * np.asarray(d) / np.linalg.norm(d)
        hand[f"thumb.{seg}"] = at.copy()
    wrist = np.array(left["wrist"])
    for key, v in hand.items():
        left[key] = tuple(wrist + v)
    shoulder = np.array(left["shoulder"])
    arm_keys = {"elbow", "wrist", *hand}
    a = np.deg2rad(arm_down_deg)
    lower = np.array([[np.cos(a), np.sin(a), 0.0], [-np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    for key, v in left.items():
        v = np.asarray(v, dtype=np.float64)
        if key in arm_keys:
            v = shoulder + lower @ (v - shoulder)        # about the forward axis, hands going down
        p[f"left.{key}"] = v
        p[f"right.{key}"] = v * np.array([-1.0, 1.0, 1.0])
    return p


def spine_point(s: float) -> np.ndarray:
    """The spine at fraction ``s`` from the hips (0) to the base of the neck (1), body frame, m."""
    return np.array([0.0, 0.960 + 0.510 * s, -0.010 - 0.025 * np.sin(np.pi * s)])


def neck_point(t: float) -> np.ndarray:
    """The neck at fraction ``t`` from its base (0) to the head joint (1), body frame, m."""
    return (1 - t) * np.array([0.0, 1.470, 0.000]) + t * np.array([0.0, 1.580, 0.015])


# ---------------------------------------------------------------------------------------- building
@dataclass(frozen=True)
class JointSpec:
    """One joint of a profile: its name, its parent's name (None for the root), where it
    is (body frame, metres), and the point its End Site reaches, if it has one."""

    name: str
    parent: str | None
    at: tuple[float, float, float]
    end: tuple[float, float, float] | None = None


def build_rig(joints: list[JointSpec], *, name: str, units_per_metre: float, up: str = "+Y",
              forward: str = "+Z", bone_axes: bool = False, channels: str = "ZXY",
              root_channels: tuple[str, ...] = (), roll_deg: dict[str, float] | None = None) -> Rig:
    """A rig from joint positions in the body frame.

    Parameters
    ----------
    joints : list of JointSpec
        Parents before children; written in depth-first order whatever the list's order.
    name : str
    units_per_metre : float
        Lengths are scaled from metres by this.
    up, forward : str
        The rig's world axes; the body frame is turned into them.
    bone_axes : bool
        False: every rest rotation is the identity and offsets are world differences (the
        BVH and VRM way). True: each joint's frame has its local X along its bone (towards
        its first child, or its End Site, or on from its parent for a leaf; on the right
        side along -X, as Unreal's rigs do), local Z as near the forward axis as that
        allows, and offsets expressed in the parent's frame.
    channels : str
        Euler order of every joint's rotation channels (e.g. ``"ZXY"``).
    root_channels : tuple of str
        Names of joints that also get position channels (the root always does).
    roll_deg : dict of str -> float, optional
        An extra rest rotation of these joints about their own bone (degrees), with the
        children placed where they were: the same pose with rolled bone frames.
    """
    frame = body_frame(up, forward)                        # rig world -> body frame
    tree = _JointTree.of(joints)
    world = np.broadcast_to(frame, (tree.n, 3, 3)).copy()  # body-frame rotations of the world's identity
    if bone_axes:
        for k, nm in enumerate(tree.order):
            if tree.by_name[nm].parent is not None and not nm.startswith("ik_"):
                world[k] = _bone_frame(tree, k, nm)
    for nm, deg in (roll_deg or {}).items():
        world[tree.index[nm]] = _rolled(tree, world, nm, deg)
    local, offsets = _local_frames(tree, frame, world)
    rot = tuple(f"{axis}rotation" for axis in channels)
    chans = [(("Xposition", "Yposition", "Zposition") + rot) if (tree.parents[k] < 0 or nm in root_channels) else rot
             for k, nm in enumerate(tree.order)]
    skeleton = Skeleton(names=tree.order, parents=tree.parents, offsets=units_per_metre * offsets, channels=chans,
                        end_sites=_end_sites(tree, world, units_per_metre))
    local = _orthonormal(local)
    return Rig(skeleton=skeleton, rest_rotations=local, units_per_metre=units_per_metre, up=up, forward=forward,
               name=name)


@dataclass(frozen=True, eq=False)
class _JointTree:
    """A rig's joints in depth-first order, with their children, body-frame positions and parents."""

    by_name: dict[str, JointSpec]
    kids: dict[str | None, list[str]]   # parent name (None: the roots) -> children's names, in list order
    order: list[str]                    # depth-first
    index: dict[str, int]               # name -> place in ``order``
    pos: np.ndarray                     # (n, 3) body-frame positions, metres
    parents: np.ndarray                 # (n,) int, -1 for the root

    @property
    def n(self) -> int:
        return len(self.order)

    @classmethod
    def of(cls, joints: list[JointSpec]) -> _JointTree:
        """The tree of ``joints`` (parents before children)."""
        by_name = {j.name: j for j in joints}
        kids: dict[str | None, list[str]] = {}
        for j in joints:
            kids.setdefault(j.parent, []).append(j.name)
        order: list[str] = []
        stack = list(reversed(kids.get(None, [])))
        while stack:
            nm = stack.pop()
            order.append(nm)
            stack.extend(reversed(kids.get(nm, [])))
        index = {nm: k for k, nm in enumerate(order)}
        pos = np.array([by_name[nm].at for nm in order], dtype=np.float64)
        parents = np.array([-1 if by_name[nm].parent is None else index[by_name[nm].parent] for nm in order])
        return cls(by_name=by_name, kids=kids, order=order, index=index, pos=pos, parents=parents)


def _bone_frame(tree: _JointTree, k: int, nm: str) -> np.ndarray:
    """Joint ``k``'s (3, 3) body-frame axes: local X along its bone (-X on the right side),
    local Z as near the forward axis as that allows."""
    children = tree.kids.get(nm, [])
    if children:
        x = tree.pos[tree.index[children[0]]] - tree.pos[k]
    elif tree.by_name[nm].end is not None:
        x = np.asarray(tree.by_name[nm].end) - tree.pos[k]
    else:
        x = tree.pos[k] - tree.pos[tree.parents[k]]
    x = x / np.linalg.norm(x)
    if _is_right(nm):
        x = -x
    ref = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    z = ref - (ref @ x) * x
    z /= np.linalg.norm(z)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _rolled(tree: _JointTree, world: np.ndarray, nm: str, deg: float) -> np.ndarray:
    """Joint ``nm``'s body-frame axes turned ``deg`` degrees about its own bone."""
    k = tree.index[nm]
    children = tree.kids.get(nm, [])
    target = tree.pos[tree.index[children[0]]] if children else np.asarray(tree.by_name[nm].end or tree.pos[k] + 1e-3)
    axis = target - tree.pos[k]
    return _about(axis / np.linalg.norm(axis), np.deg2rad(deg)) @ world[k]


def _local_frames(tree: _JointTree, frame: np.ndarray, world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's rest rotation and offset (metres) in its parent's frame (the root's: the rig world's)."""
    local = np.empty((tree.n, 3, 3))
    offsets = np.empty((tree.n, 3))
    pos, parents = tree.pos, tree.parents
    for k in range(tree.n):
        p = parents[k]
        if p < 0:
            local[k] = frame.T @ world[k]         # rig world <- joint: back from the body frame
            offsets[k] = frame.T @ pos[k]
        else:
            local[k] = world[p].T @ world[k]
            offsets[k] = world[p].T @ (pos[k] - pos[p])
    return local, offsets


def _end_sites(tree: _JointTree, world: np.ndarray, units_per_metre: float) -> dict[int, np.ndarray]:
    """The End Site offsets (rig units, in the joint's frame) of the leaves that have one."""
    end_sites = {}
    for k, nm in enumerate(tree.order):
        if tree.by_name[nm].end is not None and not tree.kids.get(nm):
            end_sites[k] = units_per_metre * (world[k].T @ (np.asarray(tree.by_name[nm].end) - tree.pos[k]))
    return end_sites


def _is_right(name: str) -> bool:
    return name.endswith("_r")


def _about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` (radians) about the unit ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def _orthonormal(r: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(r)
    return u @ vt


# ---------------------------------------------------------------------------------------- profiles
def _humanoid(names: dict[str, str], *, spine: dict[str, float], neck: dict[str, float],
              arm_down_deg: float = 0.0, finger_segments: dict[str, tuple[str, ...]],
              side_name, parents: dict[str, str], tips: set[str] = frozenset(),
              extra: list[JointSpec] = ()) -> list[JointSpec]:
    """Joint specs of a humanoid in one naming convention.

    ``names``: role -> joint name for the trunk (``hips``, ``head``, ``head_top``); ``spine``
    and ``neck``: joint name -> fraction along; ``side_name(side, part)`` names a side's joint
    (``part`` is clavicle, upper_arm, forearm, hand, upper_leg, lower_leg, foot, toes, toe_end,
    or ``<finger>.<segment>``); ``finger_segments``: the segments each finger has as joints
    (``tip`` included where the convention has fingertip joints); ``parents``: joint -> parent
    for the trunk; ``tips``: the trunk roles that are joints rather than End Sites.
    """
    pts = humanoid_points(arm_down_deg=arm_down_deg)
    specs: list[JointSpec] = []
    trunk = list(spine.items()) + list(neck.items())
    at = {nm: spine_point(s) for nm, s in spine.items()} | {nm: neck_point(t) for nm, t in neck.items()}
    at[names["hips"]] = spine_point(0.0)
    at[names["head"]] = pts["head"]
    head_end = None if "head_top" in tips else tuple(pts["head_top"])
    specs.append(JointSpec(names["hips"], parents.get(names["hips"]), tuple(at[names["hips"]])))
    for nm, _ in trunk:
        specs.append(JointSpec(nm, parents[nm], tuple(at[nm])))
    specs.append(JointSpec(names["head"], parents[names["head"]], tuple(pts["head"]), head_end))
    if "head_top" in tips:
        specs.append(JointSpec(names["head_top"], names["head"], tuple(pts["head_top"]), tuple(pts["head_top"])))
    for side in SIDES:
        q = {k.split(".", 1)[1]: v for k, v in pts.items() if k.startswith(side + ".")}
        arm = [("clavicle", "clavicle", parents["clavicle"]), ("upper_arm", "shoulder", None),
               ("forearm", "elbow", None), ("hand", "wrist", None)]
        prev = None
        for part, point, parent in arm:
            nm = side_name(side, part)
            specs.append(JointSpec(nm, parent if parent else prev, tuple(q[point])))
            prev = nm
        hand = prev
        for finger, segs in finger_segments.items():
            prev = hand
            for k, seg in enumerate(segs):
                nm = side_name(side, f"{finger}.{seg}")
                end = tuple(q[f"{finger}.tip"]) if k == len(segs) - 1 else None   # the fingertip
                specs.append(JointSpec(nm, prev, tuple(q[f"{finger}.{seg}"]), end))
                prev = nm
        leg = [("upper_leg", "hip", parents["upper_leg"]), ("lower_leg", "knee", None), ("foot", "ankle", None),
               ("toes", "ball", None)]
        prev = None
        for part, point, parent in leg:
            nm = side_name(side, part)
            last = part == "toes" and "toe_end" not in tips
            specs.append(JointSpec(nm, parent if parent else prev, tuple(q[point]), tuple(q["toe"]) if last else None))
            prev = nm
        if "toe_end" in tips:
            specs.append(JointSpec(side_name(side, "toe_end"), prev, tuple(q["toe"]), tuple(q["toe"])))
    specs.extend(extra)
    return specs


def _mixamo(prefix: str) -> Rig:
    parts = {"clavicle": "Shoulder", "upper_arm": "Arm", "forearm": "ForeArm", "hand": "Hand",
             "upper_leg": "UpLeg", "lower_leg": "Leg", "foot": "Foot", "toes": "ToeBase", "toe_end": "Toe_End"}
    digit = {"meta": 1, "prox": 2, "dist": 3, "tip": 4}

    def side_name(side: str, part: str) -> str:
        s = "Left" if side == "left" else "Right"
        if "." in part:
            finger, seg = part.split(".")
            k = digit[seg] if finger == "thumb" else {"prox": 1, "inter": 2, "dist": 3, "tip": 4}[seg]
            return f"{prefix}{s}Hand{finger.capitalize()}{k}"
        return f"{prefix}{s}{parts[part]}"

    p = prefix
    specs = _humanoid(
        {"hips": p + "Hips", "head": p + "Head", "head_top": p + "HeadTop_End"},
        spine={p + "Spine": 0.20, p + "Spine1": 0.45, p + "Spine2": 0.72}, neck={p + "Neck": 0.0},
        finger_segments={"thumb": ("meta", "prox", "dist", "tip")}
        | {f: ("prox", "inter", "dist", "tip") for f in ("index", "middle", "ring", "pinky")},
        side_name=side_name, tips={"head_top", "toe_end"},
        parents={p + "Spine": p + "Hips", p + "Spine1": p + "Spine", p + "Spine2": p + "Spine1",
                 p + "Neck": p + "Spine2", p + "Head": p + "Neck", "clavicle": p + "Spine2", "upper_leg": p + "Hips"})
    return build_rig(specs, name="mixamo" if prefix else "mixamo-plain", units_per_metre=100.0, channels="ZXY")


def _vrm() -> Rig:
    seg_names = {"meta": "Metacarpal", "prox": "Proximal", "inter": "Intermediate", "dist": "Distal"}
    parts = {"clavicle": "Shoulder", "upper_arm": "UpperArm", "forearm": "LowerArm", "hand": "Hand",
             "upper_leg": "UpperLeg", "lower_leg": "LowerLeg", "foot": "Foot", "toes": "Toes"}

    def side_name(side: str, part: str) -> str:
        if "." in part:
            finger, seg = part.split(".")
            finger = "Little" if finger == "pinky" else finger.capitalize()
            return f"{side}{finger}{seg_names[seg]}"
        return f"{side}{parts[part]}"

    pts = humanoid_points()
    eyes = [JointSpec(f"{side}Eye", "head", tuple(pts[f"{side}.eye"]),
                      tuple(pts[f"{side}.eye"] + np.array([0.0, 0.0, 0.02]))) for side in SIDES]
    specs = _humanoid(
        {"hips": "hips", "head": "head", "head_top": "headTop"},
        spine={"spine": 0.22, "chest": 0.50, "upperChest": 0.75}, neck={"neck": 0.0},
        finger_segments={"thumb": ("meta", "prox", "dist")}
        | {f: ("prox", "inter", "dist") for f in ("index", "middle", "ring", "pinky")},
        side_name=side_name, extra=eyes,
        parents={"spine": "hips", "chest": "spine", "upperChest": "chest", "neck": "upperChest", "head": "neck",
                 "clavicle": "upperChest", "upper_leg": "hips"})
    return build_rig(specs, name="vrm", units_per_metre=1.0, channels="ZXY")


def _unreal() -> Rig:
    parts = {"clavicle": "clavicle", "upper_arm": "upperarm", "forearm": "lowerarm", "hand": "hand",
             "upper_leg": "thigh", "lower_leg": "calf", "foot": "foot", "toes": "ball"}

    def side_name(side: str, part: str) -> str:
        s = side[0]
        if "." in part:
            finger, seg = part.split(".")
            if seg == "meta" and finger != "thumb":
                return f"{finger}_metacarpal_{s}"
            k = {"meta": 1, "prox": 2, "dist": 3}[seg] if finger == "thumb" else {"prox": 1, "inter": 2, "dist": 3}[seg]
            return f"{finger}_{k:02d}_{s}"
        return f"{parts[part]}_{s}"

    down = 45.0
    pts = humanoid_points(arm_down_deg=down)
    extra = [JointSpec("ik_foot_root", "root", (0.0, 0.0, 0.0)), JointSpec("ik_hand_root", "root", (0.0, 0.0, 0.0)),
             JointSpec("ik_hand_gun", "ik_hand_root", tuple(pts["right.wrist"]))]
    for side in SIDES:
        s = side[0]
        sh, el, wr = pts[f"{side}.shoulder"], pts[f"{side}.elbow"], pts[f"{side}.wrist"]
        hip, knee, ankle = pts[f"{side}.hip"], pts[f"{side}.knee"], pts[f"{side}.ankle"]
        extra += [JointSpec(f"upperarm_twist_01_{s}", f"upperarm_{s}", tuple(sh + (el - sh) / 3)),
                  JointSpec(f"upperarm_twist_02_{s}", f"upperarm_{s}", tuple(sh + 2 * (el - sh) / 3)),
                  JointSpec(f"lowerarm_twist_01_{s}", f"lowerarm_{s}", tuple(el + 2 * (wr - el) / 3)),
                  JointSpec(f"lowerarm_twist_02_{s}", f"lowerarm_{s}", tuple(el + (wr - el) / 3)),
                  JointSpec(f"thigh_twist_01_{s}", f"thigh_{s}", tuple(hip + (knee - hip) / 3)),
                  JointSpec(f"calf_twist_01_{s}", f"calf_{s}", tuple(knee + (ankle - knee) / 2)),
                  JointSpec(f"ik_foot_{s}", "ik_foot_root", tuple(ankle)),
                  JointSpec(f"ik_hand_{s}", "ik_hand_gun", tuple(wr))]
    specs = [JointSpec("root", None, (0.0, 0.0, 0.0))] + _humanoid(
        {"hips": "pelvis", "head": "head", "head_top": "head_top"},
        spine={"spine_01": 0.10, "spine_02": 0.28, "spine_03": 0.46, "spine_04": 0.64, "spine_05": 0.82},
        neck={"neck_01": 0.0, "neck_02": 0.5}, arm_down_deg=down,
        finger_segments={"thumb": ("meta", "prox", "dist")}
        | {f: ("meta", "prox", "inter", "dist") for f in ("index", "middle", "ring", "pinky")},
        side_name=side_name, extra=extra,
        parents={"pelvis": "root", "spine_01": "pelvis", "spine_02": "spine_01", "spine_03": "spine_02",
                 "spine_04": "spine_03", "spine_05": "spine_04", "neck_01": "spine_05", "neck_02": "neck_01",
                 "head": "neck_02", "clavicle": "spine_05", "upper_leg": "pelvis"})
    return build_rig(specs, name="unreal", units_per_metre=100.0, up="+Z", forward="-Y", bone_axes=True,
                     channels="XYZ", root_channels=("pelvis",))


def _cmu() -> Rig:
    pts = humanoid_points()

    def side_name(side: str, part: str) -> str:
        s = "Left" if side == "left" else "Right"
        return {"clavicle": f"{s}Shoulder", "upper_arm": f"{s}Arm", "forearm": f"{s}ForeArm", "hand": f"{s}Hand",
                "upper_leg": f"{s}UpLeg", "lower_leg": f"{s}Leg", "foot": f"{s}Foot", "toes": f"{s}ToeBase"}[part]

    extra = []
    for side in SIDES:
        s, c = ("Left", "L") if side == "left" else ("Right", "R")
        wrist = pts[f"{side}.wrist"]
        base = wrist + 0.5 * (pts[f"{side}.middle.prox"] - wrist)
        extra += [JointSpec(f"{c}HipJoint", "Hips", tuple(spine_point(0.0))),
                  JointSpec(f"{s}FingerBase", f"{s}Hand", tuple(base)),
                  JointSpec(f"{s}HandIndex1", f"{s}FingerBase", tuple(pts[f"{side}.middle.prox"]),
                            tuple(pts[f"{side}.middle.tip"])),
                  JointSpec(f"{c}Thumb", f"{s}Hand", tuple(pts[f"{side}.thumb.prox"]), tuple(pts[f"{side}.thumb.tip"]))]
    specs = _humanoid(
        {"hips": "Hips", "head": "Head", "head_top": "HeadTop"},
        spine={"LowerBack": 0.0, "Spine": 0.35, "Spine1": 0.72}, neck={"Neck": 0.0, "Neck1": 0.5},
        finger_segments={}, side_name=side_name, extra=[],
        parents={"LowerBack": "Hips", "Spine": "LowerBack", "Spine1": "Spine", "Neck": "Spine1", "Neck1": "Neck",
                 "Head": "Neck1", "clavicle": "Spine1", "upper_leg": "LHipJoint"})
    # the legs hang from LHipJoint / RHipJoint, which sit on the hips (zero offsets, as in the conversions)
    fixed = []
    for spec in specs:
        if spec.name == "RightUpLeg":
            spec = JointSpec(spec.name, "RHipJoint", spec.at, spec.end)
        fixed.append(spec)
    return build_rig(fixed + extra, name="cmu", units_per_metre=100.0, channels="ZYX")


def _smplx() -> Rig:
    skeleton = smplx.smplx_skeleton()
    n = skeleton.n_joints
    return Rig(skeleton=skeleton, rest_rotations=np.broadcast_to(np.eye(3), (n, 3, 3)).copy(),
               units_per_metre=smplx.CM_PER_M, up="+Y", forward="+Z", name="smplx")


_PROFILES = {
    "mixamo": lambda: _mixamo("mixamorig:"),
    "mixamo-plain": lambda: _mixamo(""),
    "vrm": _vrm,
    "unreal": _unreal,
    "cmu": _cmu,
    "smplx": _smplx,
}
PROFILE_NAMES = tuple(_PROFILES)


@functools.cache
def _cached(name: str) -> Rig:
    return _PROFILES[name]()


def profile(name: str) -> Rig:
    """The built-in rig called ``name`` (one of :data:`PROFILE_NAMES`).

    Raises
    ------
    RetargetError
        For an unknown name (the message lists the known ones).
    """
    key = name.lower()
    if key not in _PROFILES:
        raise RetargetError(name, f"no such skeleton profile; built-in profiles are {', '.join(PROFILE_NAMES)} "
                                  "(or give a .bvh file or a skinned .glb/.gltf)")
    return _cached(key)



def up_vector(rig: Rig) -> np.ndarray:
    """[shape=(3,)] the rig's world up (its ``up``, +Y when it has none)."""
    return axis_vector(rig.up or "+Y")

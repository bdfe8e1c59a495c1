"""Finding the body in a skeleton, and matching two bodies joint to joint.

Names alone cannot say what a joint is: one rig's ``LeftShoulder`` is the clavicle (ZEGGS,
Mixamo, MotionBuilder), another's is the upper arm (many mocap exports, SMPL-X's
``left_shoulder``). So roles come from the hierarchy and the rest pose
(docs/design.md, "Retargeting"), and names are read only for what they say without
ambiguity: the side (``Left``, ``right``, ``L``/``R``, ``_l``, ``.R`` ...), which finger,
which segment of a finger, and helper joints (``twist``, ``roll``, ``End``).

- An arm or a leg is a chain of at least three joints of one side hanging from an
  unsided joint; of a side's chains, the one attached highest up the hierarchy (or named
  so: arm, hand, elbow ... against leg, knee, foot ...) is the arm, the lowest the leg.
- Along an arm, from where it leaves the spine, the hand is the first joint with two or
  more finger children (else the joint named hand or wrist, else the chain's end); the
  forearm is its parent, the upper arm the forearm's parent, and a clavicle only when
  another joint sits between the upper arm and the spine.
- The chest is where the arms leave the spine, the hips where the legs leave it; the
  joints between them are the spine; the chain from the chest to the head the neck.
- Along a leg the thigh and shin are the two consecutive longest bones; then foot and toes.
- Joints that coincide with their parent, and helper joints, take no role.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import RetargetError
from .rig import Rig, axis_vector, nearest_axis

# the words of a joint name: capitalised or lower-case runs, all-capital runs, numbers
NAME_WORDS = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+")
_LEFT = {"left", "l", "lf", "lft"}
_RIGHT = {"right", "r", "rt", "rgt"}
# Joints that are not a body part of their own: twist and helper bones, ends of chains.
_HELPER = {"twist", "roll", "helper", "aux", "ik", "pole", "target", "prop", "weapon", "socket", "attach",
           "corrective", "adjust", "nub"}
_TIP = {"end", "tip", "top", "nub", "site", "endsite"}
# Namespace-like leading tokens that say nothing about the joint.
_PREFIX = {"mixamorig", "bip", "def", "org", "mch", "j", "cc", "base", "jnt", "bn", "b"}
_ARM_WORDS = {"arm", "hand", "wrist", "elbow", "clavicle", "collar", "shoulder", "shldr", "finger", "thumb",
              "index", "middle", "ring", "pinky", "little", "forearm", "fore", "upperarm", "lowerarm", "palm",
              "scapula", "carpal", "metacarpal", "bicep", "biceps"}
_LEG_WORDS = {"leg", "thigh", "knee", "foot", "ankle", "toe", "toes", "hip", "calf", "shin", "ball", "upleg",
              "heel", "femur", "upperleg", "lowerleg"}
FINGERS = ("thumb", "index", "middle", "ring", "pinky")
_FINGER_WORDS = {"thumb": "thumb", "index": "index", "middle": "middle", "mid": "middle", "ring": "ring",
                 "pinky": "pinky", "pinkie": "pinky", "little": "pinky"}
_SEGMENT_WORDS = {"metacarpal": "meta", "meta": "meta", "carpal": "meta", "proximal": "prox", "prox": "prox",
                  "intermediate": "inter", "inter": "inter", "medial": "inter", "distal": "dist", "dist": "dist"}
# Finger segments from the hand outwards; digits in names count along these.
FINGER_SEGMENTS = ("meta", "prox", "inter", "dist", "tip")
THUMB_SEGMENTS = ("meta", "prox", "dist", "tip")
_SEGMENT_NAMES = {"meta": "metacarpal", "prox": "proximal", "inter": "intermediate", "dist": "distal",
                  "tip": "tip"}
# Relative to the skeleton's longest offset, a joint closer than this to its parent coincides with it.
_COINCIDENT = 1e-6


# ---------------------------------------------------------------------------------------- names
def name_tokens(name: str) -> list[str]:
    """Lower-case words and numbers of a joint name, its namespace (``mixamorig:``) dropped."""
    base = re.split(r"[:|]", name)[-1]
    return [t.lower() for t in NAME_WORDS.findall(base)]


def side_of(name: str) -> str | None:
    """``"left"``, ``"right"`` or None, from the name's words (Left, l_, _R, .L, lShldr ...)."""
    base = re.split(r"[:|]", name)[-1]
    for m in NAME_WORDS.finditer(base):
        t = m.group().lower()
        if t in _LEFT or t in _RIGHT:
            if len(t) == 1 and base[m.end():m.end() + 1].isdigit():
                continue                        # L5, R2: vertebrae and numbering, not sides
            return "left" if t in _LEFT else "right"
        for word, side in (("left", "left"), ("right", "right")):
            if t.startswith(word) and len(t) > len(word):
                return side                     # leftarm, rightupleg
    return None


def _words(name: str) -> list[str]:
    """The name's tokens without side markers and namespace-like prefixes."""
    out = []
    for t in name_tokens(name):
        if t in _LEFT or t in _RIGHT:
            continue
        for word in ("left", "right"):
            if t.startswith(word) and len(t) > len(word):
                t = t[len(word):]
        out.append(t)
    while out and out[0] in _PREFIX:
        out = out[1:]
    return out


def is_helper(name: str) -> bool:
    """A twist, roll or other helper joint (never a body part)."""
    return any(t in _HELPER for t in name_tokens(name))


def is_tip(name: str) -> bool:
    """A joint that only marks the end of a chain (``HeadTop_End``, ``LeftToe_End``, ``hand_tip``)."""
    return any(t in _TIP for t in name_tokens(name))


def name_key(name: str) -> str:
    """A normalised name for matching joints that have no body role (eyes, jaw ...):
    side, then the words (case, separators, namespace and prefixes dropped)."""
    words = [_FINGER_WORDS.get(w, w) for w in _words(name)]
    return f"{side_of(name) or ''}:{''.join(words)}"


# ---------------------------------------------------------------------------------------- body
@dataclass(frozen=True)
class Arm:
    """Joint indices of one arm; ``fingers[(finger, segment)]`` for the fingers found."""

    clavicle: int | None
    upper: int
    fore: int
    hand: int
    fingers: dict[tuple[str, str], int] = field(default_factory=dict)


@dataclass(frozen=True)
class Leg:
    """Joint indices of one leg."""

    upper: int
    lower: int
    foot: int
    toes: int | None = None
    toe_tip: int | None = None


@dataclass(frozen=True, eq=False)
class Body:
    """Where the body parts of a rig are (joint indices), and the rig's axes.

    ``up`` and ``forward`` are the rig's own when it has them, else found from the rest pose:
    up along hips -> chest, left along the right upper arm -> the left one, each the nearest
    coordinate axis.
    """

    hips: int
    spine: tuple[int, ...]
    chest: int
    neck: tuple[int, ...]
    head: int | None
    head_tip: int | None
    arms: dict[str, Arm]
    legs: dict[str, Leg]
    up: str
    forward: str

    def roles(self) -> dict[int, str]:
        """Joint index -> what it is ("left upper arm", "spine 2/3", "right index proximal" ...)."""
        out = {self.hips: "hips"}
        for k, j in enumerate(self.spine):
            out[j] = f"spine {k + 1}/{len(self.spine)}"
        out[self.chest] = "chest" if self.chest != self.hips else "hips"
        for k, j in enumerate(self.neck):
            out[j] = f"neck {k + 1}/{len(self.neck)}"
        if self.head is not None:
            out[self.head] = "head"
        if self.head_tip is not None:
            out[self.head_tip] = "head tip"
        for side, arm in self.arms.items():
            if arm.clavicle is not None:
                out[arm.clavicle] = f"{side} clavicle"
            out[arm.upper] = f"{side} upper arm"
            out[arm.fore] = f"{side} forearm"
            out[arm.hand] = f"{side} hand"
            for (finger, seg), j in arm.fingers.items():
                out[j] = f"{side} {finger} {_SEGMENT_NAMES[seg]}"
        for side, leg in self.legs.items():
            for part, j in (("upper leg", leg.upper), ("lower leg", leg.lower), ("foot", leg.foot),
                            ("toes", leg.toes), ("toe tip", leg.toe_tip)):
                if j is not None:
                    out[j] = f"{side} {part}"
        return out


class _Tree:
    """Children, depths and rest positions of a rig, with the questions the finder asks."""

    def __init__(self, rig: Rig):
        sk = rig.skeleton
        self.names = list(sk.names)
        self.parents = np.asarray(sk.parents, dtype=int)
        n = len(self.names)
        self.children: list[list[int]] = [[] for _ in range(n)]
        self.depth = np.zeros(n, dtype=int)
        for j in range(1, n):
            self.children[self.parents[j]].append(j)
            self.depth[j] = self.depth[self.parents[j]] + 1
        self.pos = rig.rest_world()[1]
        length = np.linalg.norm(np.asarray(sk.offsets, dtype=np.float64), axis=1)
        scale = max(float(length.max()), 1e-12)
        self.coincident = length <= _COINCIDENT * scale
        self.coincident[0] = False
        self.helper = np.array([is_helper(nm) for nm in self.names])
        self.tip = np.array([is_tip(nm) for nm in self.names])
        self.side = [side_of(nm) for nm in self.names]
        # A joint that can be a body part: not a helper, not on top of its parent.
        self.part = ~self.coincident & ~self.helper
        self.size = np.zeros(n, dtype=int)            # body-part joints in each subtree
        for j in range(n - 1, -1, -1):
            self.size[j] += int(self.part[j] and not self.tip[j])
            if self.parents[j] >= 0:
                self.size[self.parents[j]] += self.size[j]

    def subtree(self, j: int) -> list[int]:
        out, stack = [], [j]
        while stack:
            k = stack.pop()
            out.append(k)
            stack.extend(self.children[k])
        return sorted(out)

    def ancestors(self, j: int) -> list[int]:
        """``j``'s ancestors, nearest first."""
        out = []
        j = int(self.parents[j])
        while j >= 0:
            out.append(j)
            j = int(self.parents[j])
        return out

    def lca(self, a: int, b: int) -> int:
        up_a = [a, *self.ancestors(a)]
        up_b = {b, *self.ancestors(b)}
        return next(j for j in up_a if j in up_b)

    def main_path(self, top: int, *, allow=lambda j: True) -> list[int]:
        """From ``top`` down the child with the most body-part joints below it, to a leaf."""
        path = [top]
        j = top
        while True:
            kids = [c for c in self.children[j] if allow(c) and (self.size[c] > 0 or self.tip[c])]
            if not kids:
                return path
            j = max(kids, key=lambda c: (self.size[c], -c))
            path.append(j)

    def words(self, joints) -> set[str]:
        return {w for j in joints for w in _words(self.names[j])}


def _limbs(tree: _Tree) -> dict[str, list[int]]:
    """Per side, the tops of chains of at least three body-part joints of that side."""
    out: dict[str, list[int]] = {"left": [], "right": []}
    for j, side in enumerate(tree.side):
        if side is None:
            continue
        p = int(tree.parents[j])
        if p >= 0 and tree.side[p] == side:
            continue
        if tree.size[j] >= 3:
            out[side].append(j)
    return out


def _split_limbs(tree: _Tree, tops: list[int]) -> tuple[int | None, int | None]:
    """(arm top, leg top) among one side's limb tops."""
    if not tops:
        return None, None

    def score(top: int, words: set[str]) -> int:
        w = tree.words(tree.subtree(top))
        return len(w & words)

    attach = {t: int(tree.depth[tree.parents[t]]) if tree.parents[t] >= 0 else -1 for t in tops}
    arm_pref = {t: (score(t, _ARM_WORDS) - score(t, _LEG_WORDS), attach[t]) for t in tops}
    if len(tops) == 1:
        t = tops[0]
        return (None, t) if arm_pref[t][0] < 0 else (t, None)
    arm = max(tops, key=lambda t: arm_pref[t])
    rest = [t for t in tops if t != arm]
    leg = max(rest, key=lambda t: (-arm_pref[t][0], -attach[t]))
    return arm, leg


def _finger_children(tree: _Tree, j: int) -> list[int]:
    return [c for c in tree.children[j] if tree.part[c] and not tree.tip[c] and tree.size[c] > 0]


def _find_arm(tree: _Tree, top: int) -> Arm | None:
    path = [j for j in tree.main_path(top) if tree.part[j] and not tree.tip[j]]
    hand = None
    for k, j in enumerate(path):
        if k >= 2 and len(_finger_children(tree, j)) >= 2:
            hand = j
            break
    if hand is None:
        named = [j for j in path[2:] if _words(tree.names[j])[-1:] in (["hand"], ["wrist"])]
        hand = named[0] if named else (path[-1] if len(path) >= 3 else None)
    if hand is None:
        return None
    k = path.index(hand)
    if k < 2:
        return None
    fore, upper = path[k - 1], path[k - 2]
    clavicle = path[0] if k >= 3 else None
    return Arm(clavicle=clavicle, upper=upper, fore=fore, hand=hand, fingers=_find_fingers(tree, hand))


def _find_fingers(tree: _Tree, hand: int) -> dict[tuple[str, str], int]:
    found: dict[str, list[tuple[int, int | None, str | None]]] = {}
    for j in tree.subtree(hand)[1:]:
        if not tree.part[j]:
            continue
        words = _words(tree.names[j])
        finger = next((_FINGER_WORDS[w] for w in words if w in _FINGER_WORDS), None)
        if finger is None:
            continue
        segment = next((_SEGMENT_WORDS[w] for w in words if w in _SEGMENT_WORDS), None)
        if segment is None and tree.tip[j]:
            segment = "tip"
        digits = [int(w) for w in words if w.isdigit()]
        found.setdefault(finger, []).append((j, digits[-1] if digits else None, segment))
    out: dict[tuple[str, str], int] = {}
    for finger, joints in found.items():
        order = THUMB_SEGMENTS if finger == "thumb" else FINGER_SEGMENTS
        base = 0 if any(d == 0 for _, d, _ in joints) or finger != "thumb" else 1
        unlabelled = iter(order if finger == "thumb" else order[1:])
        for j, digit, segment in sorted(joints, key=lambda x: tree.depth[x[0]]):
            if segment is None and digit is not None and 0 <= digit - base < len(order):
                segment = order[digit - base]
            if segment is None:
                segment = next(unlabelled, None)
            if segment is not None and (finger, segment) not in out:
                out[finger, segment] = j
    return out


def _find_leg(tree: _Tree, top: int) -> Leg | None:
    path = [j for j in tree.main_path(top) if tree.part[j]]
    if len(path) < 3:
        return None
    bone = np.linalg.norm(np.diff(tree.pos[path], axis=0), axis=1)
    k = int(np.argmax(bone[:-1] + bone[1:]))
    rest = path[k + 3:]
    toes = rest[0] if rest and not tree.tip[rest[0]] else None
    tip_candidates = rest[1:] if toes is not None else rest
    toe_tip = tip_candidates[0] if tip_candidates and not tree.children[tip_candidates[0]] else None
    return Leg(upper=path[k], lower=path[k + 1], foot=path[k + 2], toes=toes, toe_tip=toe_tip)


def _find_neck(tree: _Tree, chest: int, limb_joints: set[int]) -> tuple[tuple[int, ...], int | None, int | None]:
    kids = [c for c in tree.children[chest] if c not in limb_joints and tree.side[c] is None]
    if not kids:
        return (), None, None
    top = max(kids, key=lambda c: (tree.size[c], -c))
    path = [j for j in tree.main_path(top, allow=lambda c: tree.side[c] is None and c not in limb_joints)
            if tree.part[j]]
    if not path:
        return (), None, None
    named = [j for j in path if "head" in _words(tree.names[j]) and not tree.tip[j]]
    if named:
        head = named[-1]
    elif len(path) > 1 and (tree.tip[path[-1]]):
        head = path[-2]
    else:
        head = path[-1]
    k = path.index(head)
    after = path[k + 1:]
    head_tip = None
    if after and not tree.children[after[0]] and (tree.tip[after[0]] or len(tree.children[head]) == 1):
        head_tip = after[0]
    return tuple(path[:k]), head, head_tip


def find_body(rig: Rig) -> Body:
    """Find the hips, spine, chest, neck, head, arms, fingers and legs of a rig.

    Parameters
    ----------
    rig : Rig

    Returns
    -------
    Body

    Raises
    ------
    RetargetError
        When no arm can be found (no chain of three or more joints named for a side, such
        as ``LeftArm`` or ``upperarm_l``, leaves the spine).
    """
    tree = _Tree(rig)
    arms: dict[str, Arm] = {}
    legs: dict[str, Leg] = {}
    tops: dict[str, tuple[int | None, int | None]] = {}
    for side, limb_tops in _limbs(tree).items():
        arm_top, leg_top = _split_limbs(tree, limb_tops)
        tops[side] = (arm_top, leg_top)
        arm = None if arm_top is None else _find_arm(tree, arm_top)
        if arm is not None:
            arms[side] = arm
        leg = None if leg_top is None else _find_leg(tree, leg_top)
        if leg is not None:
            legs[side] = leg
    if not arms:
        raise RetargetError(rig.name or None,
                            "found no arms: no chain of three or more joints named for a side (LeftArm, "
                            "upperarm_l, L_Hand, hand.R ...) branches off the spine")
    arm_attach = [int(tree.parents[tops[s][0]]) for s in arms]
    chest = arm_attach[0] if len(set(arm_attach)) == 1 else tree.lca(*arm_attach[:2])
    if legs:
        leg_attach = [int(tree.parents[tops[s][1]]) for s in legs]
        hips = leg_attach[0] if len(set(leg_attach)) == 1 else tree.lca(*leg_attach[:2])
        hips = tree.lca(hips, chest)
    else:
        hips = 0
    while tree.coincident[hips] and tree.parents[hips] >= 0:
        hips = int(tree.parents[hips])
    between = [j for j in tree.ancestors(chest) if j != hips and hips in tree.ancestors(j)]
    spine = tuple(j for j in reversed(between) if tree.part[j])
    limb_joints = {j for s in tops for t in tops[s] if t is not None for j in tree.subtree(t)}
    neck, head, head_tip = _find_neck(tree, chest, limb_joints)
    up, forward = rig.up, rig.forward
    if up is None or forward is None:
        up, forward = _axes(tree, hips, chest, head, arms, legs, up)
    return Body(hips=hips, spine=spine, chest=chest, neck=neck, head=head, head_tip=head_tip,
                arms=arms, legs=legs, up=up, forward=forward)


def _axes(tree: _Tree, hips: int, chest: int, head: int | None, arms: dict[str, Arm],
          legs: dict[str, Leg], up: str | None) -> tuple[str, str]:
    """Up along hips -> chest (or head); left along the right side -> the left side."""
    if up is None:
        top = chest if chest != hips else head
        up = nearest_axis(tree.pos[top] - tree.pos[hips]) if top is not None else "+Y"
    u = axis_vector(up)
    if len(arms) == 2:
        left = tree.pos[arms["left"].upper] - tree.pos[arms["right"].upper]
    elif len(legs) == 2:
        left = tree.pos[legs["left"].upper] - tree.pos[legs["right"].upper]
    else:
        side, arm = next(iter(arms.items()))
        left = (tree.pos[arm.upper] - tree.pos[chest]) * (1.0 if side == "left" else -1.0)
    left = left - (left @ u) * u
    if np.linalg.norm(left) < 1e-12:
        raise RetargetError(None, "cannot tell the rig's left from its right: its shoulders lie on the up axis")
    return up, nearest_axis(np.cross(axis_vector(nearest_axis(left)), u))


# ---------------------------------------------------------------------------------------- matching
def _chain_pairs(src: tuple[int, ...], tgt: tuple[int, ...]) -> list[tuple[int, int]]:
    """Pair two chains of different lengths at matching fractions of their length: every joint
    of the shorter chain with the joint of the longer one at the nearest position."""
    if not src or not tgt:
        return []
    short, long_, flip = (src, tgt, False) if len(src) <= len(tgt) else (tgt, src, True)
    n, m = len(short), len(long_)
    pairs = []
    for k, j in enumerate(short):
        other = long_[int(round((k + 1) * (m + 1) / (n + 1))) - 1]
        pairs.append((other, j) if flip else (j, other))
    return pairs


def match_bodies(src: Body, tgt: Body) -> list[tuple[int, int]]:
    """Source -> target joint pairs of the parts both bodies have, by role."""
    pairs = [(src.hips, tgt.hips)]
    pairs += _chain_pairs(src.spine, tgt.spine)
    if src.chest != src.hips and tgt.chest != tgt.hips:
        pairs.append((src.chest, tgt.chest))
    pairs += _chain_pairs(src.neck, tgt.neck)
    for a, b in ((src.head, tgt.head), (src.head_tip, tgt.head_tip)):
        if a is not None and b is not None:
            pairs.append((a, b))
    for side in ("left", "right"):
        if side in src.arms and side in tgt.arms:
            s, t = src.arms[side], tgt.arms[side]
            if s.clavicle is not None and t.clavicle is not None:
                pairs.append((s.clavicle, t.clavicle))
            pairs += [(s.upper, t.upper), (s.fore, t.fore), (s.hand, t.hand)]
            pairs += [(s.fingers[k], t.fingers[k]) for k in t.fingers if k in s.fingers]
        if side in src.legs and side in tgt.legs:
            s, t = src.legs[side], tgt.legs[side]
            for a, b in ((s.upper, t.upper), (s.lower, t.lower), (s.foot, t.foot), (s.toes, t.toes),
                         (s.toe_tip, t.toe_tip)):
                if a is not None and b is not None:
                    pairs.append((a, b))
    seen_s, seen_t, out = set(), set(), []
    for a, b in pairs:
        if a not in seen_s and b not in seen_t:
            out.append((a, b))
            seen_s.add(a)
            seen_t.add(b)
    return out


def match_names(src_names: list[str], tgt_names: list[str], taken_src: set[int],
                taken_tgt: set[int]) -> list[tuple[int, int]]:
    """Pairs of joints that no role covers but whose normalised names agree (eyes, jaw ...)."""
    by_key: dict[str, list[int]] = {}
    for j, nm in enumerate(src_names):
        if j not in taken_src and not is_helper(nm):
            by_key.setdefault(name_key(nm), []).append(j)
    out = []
    for j, nm in enumerate(tgt_names):
        if j in taken_tgt or is_helper(nm):
            continue
        cands = by_key.get(name_key(nm), [])
        if len(cands) == 1:
            out.append((cands[0], j))
            by_key[name_key(nm)] = []
    return out

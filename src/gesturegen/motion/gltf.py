"""glTF 2.0 out (``.glb``, ``.gltf``), and the skeleton of a user's skinned character in.

Writing (:func:`write_gltf`; docs/design.md, "glTF out"): each joint of the motion's
skeleton is a node (named as the joint, children as in the skeleton), at rest with its
OFFSET as translation and no rotation (or the given rest rotations). One animation holds a
LINEAR sampler per joint with rotation channels (its local rotation as a quaternion, glTF's
``x, y, z, w`` order) and per joint with position channels (its translation), keyed at
``k * frame_time``. glTF is metres and Y up: file lengths are multiplied by
``metres_per_unit`` (:data:`METRES_PER_UNIT`, 0.01, for the ZEGGS skeleton's centimetres);
the ZEGGS axes are glTF's already (Y up, the character facing +Z). Unless ``body=False`` a
mesh of one capsule per bone (:mod:`gesturegen.motion.body`), bound rigidly to the joints by
a skin, lets a viewer show a body. ``.glb`` is one binary file; ``.gltf`` is one JSON file
with its buffer embedded as a base64 data URI (no side ``.bin``, so the file is written
atomically like every other output).

Writing onto a character (``target=``): a copy of the user's file, everything in it kept,
with one more animation whose channels drive that file's own joint nodes. The motion must be
on the character's skeleton (:func:`read_gltf_rig`, retargeted where it came from another),
its rotation channels giving each joint's whole local rotation, rest included: a glTF
animation replaces a node's rotation, it does not add to it.

Reading (:func:`read_gltf_rig`): the skin's joints as a :class:`Skeleton` plus each joint's
rest rotation, for retargeting onto that character.

pygltflib builds and parses the documents; arrays go into the buffer in one block each.
"""

from __future__ import annotations

import base64
import json
import mimetypes
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pygltflib as gl

from .._atomic import atomic_open
from .._version import __version__
from ..errors import GestureGenError, GLTFError
from .body import capsule_body
from .kinematics import forward_kinematics
from .rotations import (
    axis_rotation,
    euler_to_quaternion_direct,
    matrix_to_euler,
    matrix_to_quaternion,
    quaternion_to_matrix,
)
from .types import Motion, Skeleton

METRES_PER_UNIT = 0.01     # ZEGGS BVH lengths are centimetres; glTF's are metres
GLTF_SUFFIXES = (".glb", ".gltf")
GENERATOR = f"gesturegen {__version__}"
ANIMATION_NAME = "gesturegen"
BODY_COLOUR = (0.78, 0.66, 0.58, 1.0)         # linear RGBA of the capsule body's material
RIG_ROTATION_CHANNELS = ("Zrotation", "Yrotation", "Xrotation")    # as the ZEGGS skeleton's
RIG_POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
_SCALE_TOLERANCE = 1e-4    # relative; a joint's scale must be uniform (and positive) to this
_DATA_URI = "data:application/octet-stream;base64,"

_COMPONENT = {np.dtype(np.float32): gl.FLOAT, np.dtype(np.uint8): gl.UNSIGNED_BYTE,
              np.dtype(np.uint16): gl.UNSIGNED_SHORT, np.dtype(np.uint32): gl.UNSIGNED_INT}
_TYPE = {1: gl.SCALAR, 3: gl.VEC3, 4: gl.VEC4, 16: gl.MAT4}


@dataclass(frozen=True, eq=False)
class GltfRig:
    """A skinned character's skeleton, as :func:`read_gltf_rig` reads it.

    Attributes
    ----------
    skeleton : Skeleton
        The skin's joints, parents before children; ``offsets`` are the joints' node
        translations in the file's units (multiplied by the uniform scales of the joints
        above, where a joint has one); the root has position channels and every joint
        :data:`RIG_ROTATION_CHANNELS`.
    rest_rotations : np.ndarray [shape=(n_joints, 3, 3)]
        Each joint's local rotation in the file's rest pose (its node's rotation).
    node_indices : np.ndarray [shape=(n_joints,), int]
        The node of each joint in the file.
    metres_per_unit : float
        Metres per skeleton unit: the scale of the nodes above the root joint (1.0 when the
        root joint is a scene root).
    parent_matrix : np.ndarray [shape=(4, 4)]
        World transform of the root joint's parent node (identity when none), glTF metres,
        Y up: where the skeleton's frame sits in the scene.
    parent_scales : np.ndarray [shape=(n_joints,)]
        Skeleton units per unit of the joint's parent node (1 unless joints are scaled): a
        joint's node translation is its local translation divided by this.
    path : Path
        The file read.
    """

    skeleton: Skeleton
    rest_rotations: np.ndarray
    node_indices: np.ndarray
    metres_per_unit: float
    parent_matrix: np.ndarray
    parent_scales: np.ndarray
    path: Path

    def rest_values(self) -> np.ndarray:
        """[shape=(n_channels,)] the rest pose as the skeleton's channel values (degrees,
        skeleton units): a motion of this one frame written onto the file leaves it as it is."""
        skel = self.skeleton
        euler = matrix_to_euler(self.rest_rotations, "".join(c[0] for c in RIG_ROTATION_CHANNELS))
        values = []
        for j, chans in enumerate(skel.channels):
            pos = dict(zip(RIG_POSITION_CHANNELS, skel.offsets[j]))
            rot = dict(zip(RIG_ROTATION_CHANNELS, euler[j]))
            values.extend(pos[c] if c in pos else rot[c] for c in chans)
        return np.asarray(values, dtype=np.float64)


# ---------------------------------------------------------------------------- building blocks
class _Buffer:
    """The one binary buffer being built: each array appended 4-byte aligned as a bufferView."""

    def __init__(self, doc: gl.GLTF2, data: bytes = b""):
        self.doc = doc
        self.parts = [data]
        self.size = len(data)
        self._pad()

    def _pad(self) -> None:
        pad = -self.size % 4
        if pad:
            self.parts.append(b"\0" * pad)
            self.size += pad

    def view(self, array: np.ndarray, *, target: int | None = None) -> int:
        data = np.ascontiguousarray(array).tobytes()
        self.doc.bufferViews.append(gl.BufferView(buffer=0, byteOffset=self.size, byteLength=len(data),
                                                  target=target))
        self.parts.append(data)
        self.size += len(data)
        self._pad()
        return len(self.doc.bufferViews) - 1

    def accessor(self, view: int, array: np.ndarray, *, byte_offset: int = 0, bounds: bool = False) -> int:
        """An accessor of ``array`` (count, ...) stored at ``byte_offset`` in ``view``."""
        flat = array.reshape(array.shape[0], -1)
        acc = gl.Accessor(bufferView=view, byteOffset=byte_offset, componentType=_COMPONENT[flat.dtype],
                          count=int(flat.shape[0]), type=_TYPE[flat.shape[1]])
        if bounds:
            acc.min, acc.max = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1

    def data(self) -> bytes:
        return b"".join(self.parts)


def _xyzw(rotations: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> glTF quaternions (..., 4) ``x, y, z, w``."""
    return matrix_to_quaternion(rotations)[..., [1, 2, 3, 0]]


def _continuous(quat: np.ndarray) -> np.ndarray:
    """Quaternions (..., F, 4) with signs flipped so that each frame's is within 90 degrees of
    the previous one's in 4-D (a LINEAR sampler then turns the short way between frames)."""
    if quat.shape[-2] < 2:
        return quat
    flip = np.einsum("...fk,...fk->...f", quat[..., 1:, :], quat[..., :-1, :]) < 0      # (..., F-1)
    odd = np.cumsum(flip, axis=-1, dtype=np.int32) & 1                                # flips so far, mod 2
    out = quat.copy()
    out[..., 1:, :] *= (1 - 2 * odd).astype(quat.dtype)[..., None]
    return out


def _check_motion(motion: Motion, where) -> None:
    skel = motion.skeleton
    values = np.asarray(motion.values)
    if values.ndim != 2 or values.shape[1] != skel.n_channels or values.shape[0] < 1:
        raise GLTFError(where, f"motion values have shape {values.shape}; expected (n_frames >= 1, "
                               f"{skel.n_channels})")
    if not np.all(np.isfinite(values)):
        k, c = (int(i) for i in np.argwhere(~np.isfinite(values))[0])
        raise GLTFError(where, f"value of {skel.channel_names[c]} in frame {k} is {values[k, c]}; "
                               "expected finite numbers")
    if not (np.isfinite(motion.frame_time) and motion.frame_time > 0):
        raise GLTFError(where, f"frame time {motion.frame_time} s; expected a positive number")
    parents = np.asarray(skel.parents, dtype=int)
    if skel.n_joints == 0 or np.any(parents >= np.arange(skel.n_joints)):
        raise GLTFError(where, "the skeleton needs at least one joint, each after its parent")
    if len(set(skel.names)) != skel.n_joints:
        raise GLTFError(where, "joint names must be unique")


def _local_quaternions(skel: Skeleton, values: np.ndarray, joints: list[int]) -> np.ndarray:
    """(len(joints), F, 4) float32 local rotations ``w, x, y, z`` of the given joints, straight
    from their Euler channels (no matrices, float32 sines: the writer's largest cost otherwise;
    glTF stores float32 anyway), joint-major as the file stores them."""
    starts = skel.channel_offsets
    n_frames = values.shape[0]
    out = np.empty((len(joints), n_frames, 4), dtype=np.float32)
    groups: dict[str, tuple[list[int], list[list[int]]]] = {}
    for k, j in enumerate(joints):
        cols = [int(starts[j]) + i for i, c in enumerate(skel.channels[j]) if c.endswith("rotation")]
        axes = "".join(skel.channels[j][col - int(starts[j])][0] for col in cols)
        if len(set(axes)) == 3:
            slots, columns = groups.setdefault(axes, ([], []))
            slots.append(k)
            columns.append(cols)
        else:                     # one or two rotation channels (or a repeated axis)
            rot = np.broadcast_to(np.eye(3), (n_frames, 3, 3))
            for col, axis in zip(cols, axes):
                rot = rot @ axis_rotation(values[:, col], axis)
            out[k] = matrix_to_quaternion(rot)
    columns_first = values.T                                                       # (C, F)
    for order, (slots, columns) in groups.items():
        # (Jg, 3, F) seen as (Jg, F, 3): each angle's frames contiguous
        angles = columns_first[np.asarray(columns)].astype(np.float32).transpose(0, 2, 1)
        quat = euler_to_quaternion_direct(angles, order, dtype=np.float32)
        if len(slots) == len(joints):
            out = quat
        else:
            out[slots] = quat
    return out


def animation_samples(motion: Motion, *, position_scale: float = 1.0
                      ) -> tuple[np.ndarray, list[int], np.ndarray, list[int], np.ndarray]:
    """What a glTF animation of ``motion`` stores, as float32 arrays.

    Returns
    -------
    times : np.ndarray [shape=(n_frames,), float32], seconds: ``k * frame_time``
    rotation_joints : list of int
        The joints with rotation channels.
    rotations : np.ndarray [shape=(len(rotation_joints), n_frames, 4), float32]
        Their local rotations, quaternions ``x, y, z, w``, signs continuous over time.
    position_joints : list of int
        The joints with position channels.
    translations : np.ndarray [shape=(len(position_joints), n_frames, 3), float32]
        Their local translations (the OFFSET, with each position channel in place of its
        component) times ``position_scale``.
    """
    skel = motion.skeleton
    values = np.asarray(motion.values, dtype=np.float64)
    rot_joints = [j for j, ch in enumerate(skel.channels) if any(c.endswith("rotation") for c in ch)]
    pos_joints = [j for j, ch in enumerate(skel.channels) if any(c.endswith("position") for c in ch)]
    quat = _continuous(_local_quaternions(skel, values, rot_joints))          # (Jr, F, 4)
    rotations = quat[..., [1, 2, 3, 0]]
    translations = np.empty((len(pos_joints), values.shape[0], 3))
    starts = skel.channel_offsets
    for k, j in enumerate(pos_joints):
        translations[k] = skel.offsets[j]
        for i, c in enumerate(skel.channels[j]):
            if c.endswith("position"):
                translations[k, :, "XYZ".index(c[0])] = values[:, int(starts[j]) + i]
    times = (np.arange(motion.n_frames) * float(motion.frame_time)).astype(np.float32)
    return times, rot_joints, rotations, pos_joints, (translations * position_scale).astype(np.float32)


def _add_animation(doc: gl.GLTF2, buffer: _Buffer, times: np.ndarray, rotations: np.ndarray,
                  rotation_nodes, translations: np.ndarray, translation_nodes, *,
                  name: str = ANIMATION_NAME) -> None:
    """Append one animation: a LINEAR sampler per node's rotations (J, F, 4) and translations
    (J, F, 3), all keyed at ``times`` (F,)."""
    anim = gl.Animation(name=name)
    t_acc = buffer.accessor(buffer.view(times), times, bounds=True)
    for block, nodes, path in ((rotations, rotation_nodes, "rotation"), (translations, translation_nodes,
                                                                         "translation")):
        if len(nodes) == 0:
            continue
        view = buffer.view(block)
        per_node = block.shape[1] * block.shape[2] * 4
        for k, node in enumerate(nodes):
            out = buffer.accessor(view, block[k], byte_offset=k * per_node)
            anim.samplers.append(gl.AnimationSampler(input=t_acc, output=out, interpolation=gl.ANIM_LINEAR))
            anim.channels.append(gl.AnimationChannel(sampler=len(anim.samplers) - 1,
                                                     target=gl.AnimationChannelTarget(node=int(node), path=path)))
    doc.animations.append(anim)


def _rest_world(offsets: np.ndarray, rest: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (J, 3, 3) and positions (J, 3) of the rest pose."""
    grot, gpos = np.empty_like(rest), np.empty_like(offsets)
    for j, p in enumerate(parents):
        if p < 0:
            grot[j], gpos[j] = rest[j], offsets[j]
        else:
            grot[j] = grot[p] @ rest[j]
            gpos[j] = gpos[p] + grot[p] @ offsets[j]
    return grot, gpos


def _add_body(doc: gl.GLTF2, buffer: _Buffer, skel: Skeleton, grot: np.ndarray, gpos: np.ndarray,
              scale: float) -> int | None:
    """The capsule body and its skin; returns the body's node, None when no bone is long enough."""
    ends = {j: gpos[j] + grot[j] @ (np.asarray(e, np.float64) * scale) for j, e in skel.end_sites.items()}
    body = capsule_body(gpos, skel.parents, ends)
    n_vert = body.positions.shape[0]
    if n_vert == 0:
        return None
    joints = np.zeros((n_vert, 4), dtype=np.uint8 if skel.n_joints <= 256 else np.uint16)
    joints[:, 0] = body.joints
    weights = np.zeros((n_vert, 4), dtype=np.float32)
    weights[:, 0] = 1.0
    index_type = np.uint16 if n_vert < 65535 else np.uint32
    attributes = gl.Attributes(
        POSITION=buffer.accessor(buffer.view(body.positions, target=gl.ARRAY_BUFFER), body.positions, bounds=True),
        NORMAL=buffer.accessor(buffer.view(body.normals, target=gl.ARRAY_BUFFER), body.normals),
        JOINTS_0=buffer.accessor(buffer.view(joints, target=gl.ARRAY_BUFFER), joints),
        WEIGHTS_0=buffer.accessor(buffer.view(weights, target=gl.ARRAY_BUFFER), weights))
    indices = body.triangles.reshape(-1).astype(index_type)
    idx = buffer.accessor(buffer.view(indices, target=gl.ELEMENT_ARRAY_BUFFER), indices, bounds=True)
    # inverse bind matrices: the inverse of each joint's rest world transform, column-major
    inverse = np.zeros((skel.n_joints, 4, 4))
    inverse[:, :3, :3] = np.swapaxes(grot, 1, 2)
    inverse[:, :3, 3] = -np.einsum("jab,jb->ja", inverse[:, :3, :3], gpos)
    inverse[:, 3, 3] = 1.0
    ibm = np.ascontiguousarray(np.swapaxes(inverse, 1, 2), dtype=np.float32)
    roots = np.flatnonzero(np.asarray(skel.parents) < 0)
    doc.skins.append(gl.Skin(name="skeleton", joints=list(range(skel.n_joints)),
                             inverseBindMatrices=buffer.accessor(buffer.view(ibm), ibm),
                             skeleton=int(roots[0]) if roots.size == 1 else None))
    doc.materials.append(gl.Material(name="body", pbrMetallicRoughness=gl.PbrMetallicRoughness(
        baseColorFactor=list(BODY_COLOUR), metallicFactor=0.0, roughnessFactor=0.8)))
    doc.meshes.append(gl.Mesh(name="body", primitives=[gl.Primitive(attributes=attributes, indices=idx,
                                                                    material=len(doc.materials) - 1)]))
    doc.nodes.append(gl.Node(name="body", mesh=len(doc.meshes) - 1, skin=len(doc.skins) - 1))
    return len(doc.nodes) - 1


def skeleton_document(motion: Motion, *, metres_per_unit: float = METRES_PER_UNIT, body: bool = True,
                      rest_rotations: np.ndarray | None = None, path=None) -> tuple[gl.GLTF2, bytes]:
    """A glTF document of ``motion`` on its own skeleton: nodes, (body,) animation.

    Returns the document (its one buffer not yet pointed at) and the buffer's bytes; see
    :func:`encode_document`. Nodes ``0 .. n_joints - 1`` are the joints in skeleton order.
    """
    where = "<motion>" if path is None else path
    _check_motion(motion, where)
    if not (np.isfinite(metres_per_unit) and metres_per_unit > 0):
        raise GLTFError(where, f"metres_per_unit is {metres_per_unit}; expected a positive number")
    skel = motion.skeleton
    n = skel.n_joints
    parents = np.asarray(skel.parents, dtype=int)
    rest = np.broadcast_to(np.eye(3), (n, 3, 3)) if rest_rotations is None else np.asarray(rest_rotations, float)
    if rest.shape != (n, 3, 3) or not np.all(np.isfinite(rest)):
        raise GLTFError(where, f"rest_rotations must be {n} finite 3x3 rotations, got shape {rest.shape}")
    offsets = np.asarray(skel.offsets, dtype=np.float64) * metres_per_unit
    doc = gl.GLTF2(asset=gl.Asset(generator=GENERATOR, version="2.0"))
    quat = _xyzw(rest)
    turned = np.abs(rest - np.eye(3)).max(axis=(1, 2)) > 1e-12
    children: list[list[int]] = [[] for _ in range(n)]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    for j, name in enumerate(skel.names):
        node = gl.Node(name=name, translation=offsets[j].tolist(), children=children[j])
        if turned[j]:
            node.rotation = quat[j].tolist()
        doc.nodes.append(node)
    buffer = _Buffer(doc)
    scene = [int(r) for r in np.flatnonzero(parents < 0)]
    if body:
        grot, gpos = _rest_world(offsets, rest, parents)
        node = _add_body(doc, buffer, skel, grot, gpos, metres_per_unit)
        if node is not None:
            scene.append(node)
    doc.scenes.append(gl.Scene(name="gesturegen", nodes=scene))
    doc.scene = 0
    times, rot_joints, rotations, pos_joints, translations = animation_samples(motion, position_scale=metres_per_unit)
    _add_animation(doc, buffer, times, rotations, rot_joints, translations, pos_joints)
    return doc, buffer.data()


def encode_document(doc: gl.GLTF2, data: bytes, *, binary: bool) -> bytes:
    """The file's bytes: a GLB (``binary``), or glTF JSON with the buffer as a data URI."""
    doc.buffers = [gl.Buffer(byteLength=len(data))] if data else []
    if binary:
        doc.set_binary_blob(data)
        return b"".join(doc.save_to_bytes())
    if data:
        doc.buffers[0].uri = _DATA_URI + base64.b64encode(data).decode("ascii")
    return doc.gltf_to_json(separators=(",", ":"), indent=None).encode("utf-8")


# ---------------------------------------------------------------------------- reading
def load_document(path: str | os.PathLike) -> gl.GLTF2:
    """Parse a ``.glb`` or ``.gltf`` file (GLTFError naming the file when it is not glTF 2.0)."""
    not_gltf = ("is not a glTF file; expected a .glb (binary glTF 2.0, starting with 'glTF') "
                "or a .gltf (glTF 2.0 JSON)")
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise GLTFError(path, f"cannot read: {exc.strerror or exc}") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if data[:4] == b"glTF":
                doc = gl.GLTF2.load_from_bytes(data)
            else:
                obj = json.loads(data.decode("utf-8-sig"))
                if not isinstance(obj, dict) or not isinstance(obj.get("asset"), dict):
                    raise GLTFError(path, not_gltf)
                doc = gl.GLTF2.gltf_from_json(data.decode("utf-8-sig"))
    except GestureGenError:
        raise
    except Exception as exc:      # noqa: BLE001 - whatever the decoder meets in a broken file
        raise GLTFError(path, f"{not_gltf} ({type(exc).__name__}: {exc})") from None
    if doc is None or not str(getattr(doc.asset, "version", "")).startswith("2"):
        raise GLTFError(path, f"{not_gltf} (no glTF 2.0 'asset' object)")
    doc._path = Path(path).parent
    return doc


def _node_name(doc: gl.GLTF2, i: int) -> str:
    return doc.nodes[i].name or f"node {i}"


def _node_transform(doc: gl.GLTF2, i: int, where) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A node's rest translation (3,), rotation (3, 3) and scale (3,), checked finite."""
    node = doc.nodes[i]

    def numbers(value, size, what):
        arr = np.asarray(value, dtype=np.float64).reshape(-1) if value is not None else None
        if arr is not None and (arr.size != size or not np.all(np.isfinite(arr))):
            raise GLTFError(where, f"node {i} ({_node_name(doc, i)!r}) has a {what} that is not {size} "
                                   f"finite numbers: {value!r}")
        return arr

    try:
        matrix = numbers(node.matrix, 16, "matrix")
        t = numbers(node.translation, 3, "translation")
        q = numbers(node.rotation, 4, "rotation")
        s = numbers(node.scale, 3, "scale")
    except (TypeError, ValueError):
        raise GLTFError(where, f"node {i} ({_node_name(doc, i)!r}) has a transform that is not numbers") from None
    if matrix is not None:
        m = matrix.reshape(4, 4).T                    # glTF matrices are column-major
        scale = np.linalg.norm(m[:3, :3], axis=0)
        if np.any(scale == 0):
            raise GLTFError(where, f"node {i} ({_node_name(doc, i)!r}) has a singular matrix")
        return m[:3, 3].copy(), m[:3, :3] / scale, scale
    if q is not None and np.linalg.norm(q) == 0:
        raise GLTFError(where, f"node {i} ({_node_name(doc, i)!r}) has a zero rotation quaternion")
    rot = np.eye(3) if q is None else quaternion_to_matrix(q[[3, 0, 1, 2]])
    return (np.zeros(3) if t is None else t), rot, (np.ones(3) if s is None else s)


def _uniform(scale: np.ndarray, rot: np.ndarray) -> float | None:
    """The one positive scale of a (scale, rotation) pair, None when it is not uniform."""
    if np.linalg.det(rot) < 0 or np.any(scale <= 0):
        return None
    s = float(np.mean(scale))
    return s if np.all(np.abs(scale - s) <= _SCALE_TOLERANCE * s) else None


def read_gltf_rig(path: str | os.PathLike, *, skin: int = 0) -> GltfRig:
    """The skeleton of a skinned character in a ``.glb`` / ``.gltf`` file.

    The joints are those of the file's skin number ``skin``, in depth-first order from their
    root; each joint's offset is its node's translation and its rest rotation its node's
    rotation (the pose the file shows without animation). Scales must be uniform and positive;
    a joint's scale is folded into its children's offsets.

    Parameters
    ----------
    path : str or os.PathLike
    skin : int
        Which skin, when the file has several.

    Returns
    -------
    GltfRig

    Raises
    ------
    GLTFError
        When the file is not glTF 2.0, has no skin, has a non-finite node transform, or its
        joints do not form one tree of scaled-uniformly nodes.
    """
    doc = load_document(path)
    joints = _skin_joints(doc, path, skin)
    parent_of = _node_parents(doc, path)
    transforms = [_node_transform(doc, i, path) for i in range(len(doc.nodes))]
    roots, above = _skin_roots(doc, path, joints, parent_of)
    order = _depth_first(doc, roots, set(joints))
    index = {node: k for k, node in enumerate(order)}
    parents = np.array([index.get(parent_of[j], -1) for j in order], dtype=int)
    parent_matrix = _matrix_above(transforms, parent_of, above)
    unit = _uniform(np.linalg.norm(parent_matrix[:3, :3], axis=0), parent_matrix[:3, :3])
    if unit is None:
        raise GLTFError(path, "the nodes above the skeleton scale it unevenly or mirror it; expected a uniform scale")
    offsets, rest, parent_scales = _joint_offsets(doc, path, order, parents, transforms)
    channels = [(RIG_POSITION_CHANNELS + RIG_ROTATION_CHANNELS) if p < 0 else RIG_ROTATION_CHANNELS
                for p in parents]
    skeleton = Skeleton(names=_joint_names(doc, order), parents=parents, offsets=offsets, channels=channels)
    return GltfRig(skeleton=skeleton, rest_rotations=rest, node_indices=np.asarray(order, dtype=int),
                   metres_per_unit=unit, parent_matrix=parent_matrix, parent_scales=parent_scales,
                   path=Path(path))


def _skin_joints(doc, path, skin: int) -> list[int]:
    """The node indices of skin number ``skin``'s joints, checked distinct and in range."""
    if not doc.skins:
        raise GLTFError(path, "has no skin (no mesh bound to a skeleton); expected a skinned character")
    if not 0 <= skin < len(doc.skins):
        raise GLTFError(path, f"has {len(doc.skins)} skins; there is no skin {skin}")
    n_nodes = len(doc.nodes)
    joints = list(doc.skins[skin].joints or [])
    if not joints or len(set(joints)) != len(joints) or any(not 0 <= j < n_nodes for j in joints):
        raise GLTFError(path, f"skin {skin} lists joints {joints[:8]}...; expected distinct node indices "
                              f"below {n_nodes}")
    return joints


def _node_parents(doc, path) -> list[int]:
    """Every node's parent node (-1 for a root), checked to form a forest."""
    n_nodes = len(doc.nodes)
    parent_of = [-1] * n_nodes
    for i, node in enumerate(doc.nodes):
        for c in node.children or []:
            if not 0 <= c < n_nodes or parent_of[c] >= 0 or c == i:
                raise GLTFError(path, f"node {i} lists child {c}, which is out of range or has another parent")
            parent_of[c] = i
    return parent_of


def _skin_roots(doc, path, joints: list[int], parent_of: list[int]) -> tuple[list[int], set[int]]:
    """The skin's root joints and the nodes they hang below (one, or the joints are not one skeleton)."""
    in_skin = set(joints)
    roots = [j for j in joints if parent_of[j] not in in_skin]
    above = {parent_of[r] for r in roots}
    for r in roots:
        a = parent_of[r]
        while a >= 0:
            if a in in_skin:
                raise GLTFError(path, f"joint {_node_name(doc, r)!r} hangs below {_node_name(doc, parent_of[r])!r}, "
                                      "a node that is not a joint of the skin; expected the joints to form one tree")
            a = parent_of[a]
    if len(above) != 1:
        raise GLTFError(path, "the skin's joints hang below different nodes; expected one skeleton")
    return roots, above


def _depth_first(doc, roots: list[int], in_skin: set[int]) -> list[int]:
    """The skin's joints depth-first from the roots, children in node order."""
    order, stack = [], sorted(roots, reverse=True)
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(c for c in reversed(doc.nodes[j].children or []) if c in in_skin)
    return order


def _matrix_above(transforms: list, parent_of: list[int], above: set[int]) -> np.ndarray:
    """The (4, 4) frame above the skeleton: the product of the transforms of the nodes it hangs below."""
    parent_matrix = np.eye(4)
    a = next(iter(above))
    while a >= 0:
        t, r, s = transforms[a]
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = r * s, t
        parent_matrix = m @ parent_matrix
        a = parent_of[a]
    return parent_matrix


def _joint_offsets(doc, path, order: list[int], parents: np.ndarray,
                   transforms: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each joint's offset (its parents' scales folded in), rest rotation and parent's scale."""
    n = len(order)
    offsets, rest = np.empty((n, 3)), np.empty((n, 3, 3))
    cumulative, parent_scales = np.empty(n), np.empty(n)
    for k, node in enumerate(order):
        t, r, s = transforms[node]
        own = _uniform(s, r)
        if own is None:
            raise GLTFError(path, f"joint {_node_name(doc, node)!r} has scale {s.tolist()}; expected a uniform, "
                                  "positive scale")
        parent_scales[k] = 1.0 if parents[k] < 0 else cumulative[parents[k]]
        cumulative[k] = parent_scales[k] * own
        offsets[k], rest[k] = t * parent_scales[k], r
    return offsets, rest, parent_scales


def _joint_names(doc, order: list[int]) -> list[str]:
    """The joints' node names, whitespace collapsed, made unique by their node index."""
    names, seen = [], set()
    for node in order:
        name = " ".join(_node_name(doc, node).split()) or f"node {node}"
        if name in seen:
            name = f"{name} ({node})"
        seen.add(name)
        names.append(name)
    return names


def rig_world_positions(rig: GltfRig, values: np.ndarray) -> np.ndarray:
    """[shape=(n_frames, n_joints, 3)], metres, glTF world (Y up): where channel ``values``
    (n_frames, n_channels) on the rig's skeleton put its joints in the file's scene."""
    _, gpos = forward_kinematics(rig.skeleton, values)
    return gpos @ rig.parent_matrix[:3, :3].T + rig.parent_matrix[:3, 3]


def rig_info(rig: GltfRig) -> dict:
    """A JSON-ready summary of a character's skeleton (``gesturegen info CHARACTER.glb``):
    ``file``, ``n_joints``, ``root``, ``metres_per_unit``, ``height_m`` (the rest pose's
    extent along world Y), ``joints`` (``name``, ``parent`` name or None, ``node``)."""
    skel = rig.skeleton
    pos = rig_world_positions(rig, rig.rest_values()[None])[0]
    return {
        "file": str(rig.path),
        "n_joints": skel.n_joints,
        "root": skel.names[0],
        "metres_per_unit": float(rig.metres_per_unit),
        "height_m": float(np.ptp(pos[:, 1])),
        "joints": [{"name": n, "parent": None if p < 0 else skel.names[p], "node": int(i)}
                   for n, p, i in zip(skel.names, skel.parents, rig.node_indices)],
    }


def format_rig_info(info: dict) -> str:
    """The text of :func:`rig_info`: a header line, then the joints as a tree."""
    lines = [f"{info['file']}: skinned character, {info['n_joints']} joints, root {info['root']}, "
             f"{info['metres_per_unit']:.6g} m per unit, {info['height_m']:.3f} m tall at rest"]
    depth: dict[str | None, int] = {None: -1}
    for j in info["joints"]:
        depth[j["name"]] = depth[j["parent"]] + 1
        lines.append(f"  {'  ' * depth[j['name']]}{j['name']}  (node {j['node']})")
    return "\n".join(lines)


# ---------------------------------------------------------------------------- onto a character
def _data_of(uri: str | None, blob: bytes | None, folder: Path, where) -> bytes:
    if uri is None:
        return blob or b""
    if uri.startswith("data:"):
        head, _, body = uri.partition(",")
        return base64.b64decode(body) if head.endswith(";base64") else body.encode("utf-8")
    try:
        return (folder / unquote(uri)).read_bytes()
    except OSError as exc:
        raise GLTFError(where, f"cannot read its resource {uri!r}: {exc.strerror or exc}") from None


def _one_buffer(doc: gl.GLTF2, where) -> bytes:
    """Every buffer of ``doc`` joined into one (bufferViews moved to match), and every image
    file it names embedded, so that the document stands alone wherever it is written."""
    folder = getattr(doc, "_path", Path())
    blob = doc.binary_blob()
    parts, starts, size = [], [], 0
    for b in doc.buffers:
        data = _data_of(b.uri, blob, folder, where)
        starts.append(size)
        pad = -len(data) % 4
        parts.append(data + b"\0" * pad)
        size += len(data) + pad
    for v in doc.bufferViews:
        if not 0 <= (v.buffer or 0) < len(starts):
            raise GLTFError(where, f"a bufferView names buffer {v.buffer}, which does not exist")
        v.byteOffset = (v.byteOffset or 0) + starts[v.buffer or 0]
        v.buffer = 0
    for image in doc.images:
        if image.uri and not image.uri.startswith("data:"):
            mime = image.mimeType or mimetypes.guess_type(image.uri)[0] or "application/octet-stream"
            data = _data_of(image.uri, None, folder, where)
            image.uri = f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"
    return b"".join(parts)


def onto_character(motion: Motion, rig: GltfRig | str | os.PathLike, *, path=None) -> tuple[gl.GLTF2, bytes]:
    """The character's document with one more animation: ``motion`` on its joints' nodes.

    ``motion`` must be on the rig's skeleton (same joint names, same parents), its rotation
    channels each joint's whole local rotation and its positions in skeleton units.
    """
    where = "<motion>" if path is None else path
    if not isinstance(rig, GltfRig):
        rig = read_gltf_rig(rig)
    _check_motion(motion, where)
    skel, target = motion.skeleton, rig.skeleton
    for j, name in enumerate(skel.names):
        if name not in target.names:
            raise GLTFError(where, f"joint {name!r} of the motion is not a joint of {rig.path}; retarget the "
                                   "motion onto that character's skeleton first")
        p = skel.parents[j]
        tp = target.parents[target.index(name)]
        if (p < 0) != (tp < 0) or (p >= 0 and skel.names[p] != target.names[tp]):
            raise GLTFError(where, f"joint {name!r} has another parent in the motion than in {rig.path}; "
                                   "retarget the motion onto that character's skeleton first")
    doc = load_document(rig.path)
    buffer = _Buffer(doc, _one_buffer(doc, rig.path))
    times, rot_joints, rotations, pos_joints, translations = animation_samples(motion)
    idx = np.array([target.index(n) for n in skel.names], dtype=int)
    scales = rig.parent_scales[idx[pos_joints]].astype(np.float32)
    translations = np.ascontiguousarray(translations / scales[:, None, None])
    names = {a.name for a in doc.animations}
    name = ANIMATION_NAME if ANIMATION_NAME not in names else f"{ANIMATION_NAME} {len(doc.animations)}"
    _add_animation(doc, buffer, times, rotations, rig.node_indices[idx[rot_joints]], translations,
                  rig.node_indices[idx[pos_joints]], name=name)
    return doc, buffer.data()


# ---------------------------------------------------------------------------- the file
def format_gltf(motion: Motion, *, binary: bool = True, metres_per_unit: float | None = None,
                body: bool = True, target: GltfRig | str | os.PathLike | None = None,
                rest_rotations: np.ndarray | None = None, path=None) -> bytes:
    """The bytes of :func:`write_gltf`'s file (``binary``: GLB, else glTF JSON)."""
    if target is not None:
        if metres_per_unit is not None or rest_rotations is not None:
            raise GLTFError(path, "with a target character, lengths and rest rotations are the character's; "
                                  "leave out metres_per_unit and rest_rotations")
        doc, data = onto_character(motion, target, path=path)
    else:
        doc, data = skeleton_document(motion, metres_per_unit=METRES_PER_UNIT if metres_per_unit is None
                                      else float(metres_per_unit), body=body, rest_rotations=rest_rotations,
                                      path=path)
    return encode_document(doc, data, binary=binary)


def write_gltf(path: str | os.PathLike, motion: Motion, *, metres_per_unit: float | None = None,
               body: bool = True, target: GltfRig | str | os.PathLike | None = None,
               rest_rotations: np.ndarray | None = None) -> None:
    """Write ``motion`` as glTF 2.0, atomically: ``.glb`` binary, ``.gltf`` JSON (buffer embedded).

    Parameters
    ----------
    path : str or os.PathLike
        Ends in ``.glb`` or ``.gltf``.
    motion : Motion
    metres_per_unit : float, optional
        Metres per unit of the motion's lengths (default :data:`METRES_PER_UNIT`, 0.01: the
        ZEGGS skeleton is in centimetres; 1.0 for a skeleton in metres, 0.0254 for inches).
    body : bool
        Add the capsule body (a skinned mesh) so that viewers show more than joints.
    target : GltfRig or path, optional
        A skinned character (:func:`read_gltf_rig` or its file): write a copy of that file
        with the motion as one more animation of its joints (the motion must be on its
        skeleton; see the module docstring). ``metres_per_unit``, ``body`` and
        ``rest_rotations`` then do not apply.
    rest_rotations : np.ndarray [shape=(n_joints, 3, 3)], optional
        The nodes' rotation at rest (default: none, the BVH rest pose). The animation still
        holds each joint's whole local rotation.

    Raises
    ------
    GLTFError
        When the motion cannot be written (non-finite values, a target it does not fit), the
        target cannot be read, or the file cannot be written.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in GLTF_SUFFIXES:
        raise GLTFError(path, f"a glTF file ends in {' or '.join(GLTF_SUFFIXES)}, not {suffix or 'nothing'}")
    data = format_gltf(motion, binary=suffix == ".glb", metres_per_unit=metres_per_unit, body=body,
                       target=target, rest_rotations=rest_rotations, path=path)
    write_bytes(path, data)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (GLTFError naming the file when it cannot)."""
    try:
        with atomic_open(path, "wb") as f:
            f.write(data)
    except GestureGenError as exc:
        raise GLTFError(path, exc.message) from None
    except OSError as exc:
        raise GLTFError(path, f"cannot write: {exc.strerror or exc}") from None

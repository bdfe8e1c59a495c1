"""Left/right mirroring (``gesturegen.motion.mirror``, ``gesturegen mirror``): the pose is the
world's reflection of the partner's pose, twice is the identity, ZEGGS's own mirror is
matched, and the written mirror joins the corpus as the take's mirror."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import soundfile as sf
from _synthetic_pairs import JOINTS, _write_pair

from gesturegen.cli import main
from gesturegen.data.takes import find_takes, mirror_stem, mirrored_stem
from gesturegen.defaults import data_dir
from gesturegen.errors import BVHError
from gesturegen.motion.bvh import read_bvh, write_bvh
from gesturegen.motion.kinematics import forward_kinematics
from gesturegen.motion.mirror import lateral_axis, mirror_motion, mirror_partners
from gesturegen.motion.types import Motion, Skeleton

ZEGGS_MORE = data_dir() / "zeggs-more"


def _skeleton(names=None, *, orders=None, turn=None) -> Skeleton:
    """The synthetic pair's two-armed skeleton; ``names`` renames joints, ``orders`` gives
    joints other Euler orders, ``turn`` a 3x3 matrix applied to every offset (the body lying
    along other axes)."""
    names = names or {}
    orders = orders or {}
    offsets = np.array([j[2] for j in JOINTS], float)
    if turn is not None:
        offsets = offsets @ np.asarray(turn).T
    order = [j[0] for j in JOINTS]
    channels = [tuple(f"{a}rotation" for a in orders.get(n, "ZYX")) for n in order]
    channels[0] = ("Xposition", "Yposition", "Zposition") + channels[0]
    parents = np.array([-1 if p is None else order.index(p) for _, p, _ in JOINTS])
    return Skeleton([names.get(n, n) for n in order], parents, offsets, channels)


def _random_motion(skeleton: Skeleton, rng, n=40) -> Motion:
    return Motion(skeleton, rng.uniform(-170, 170, size=(n, skeleton.n_channels)), 1 / 30)


def _reflection(axis: str) -> np.ndarray:
    m = np.eye(3)
    m["XYZ".index(axis), "XYZ".index(axis)] = -1
    return m


def test_the_mirrored_pose_is_the_reflection_of_the_partners_pose(rng):
    """Every joint's world position and rotation is the reflection of its partner's, for any
    Euler order (the two sides even in different orders)."""
    sk = _skeleton(orders={"Hips": "ZXY", "RightArm": "XYZ", "LeftArm": "YZX", "Head": "XZY"})
    motion = _random_motion(sk, rng)
    mirrored = mirror_motion(motion)
    partners = mirror_partners(sk)
    assert [sk.names[k] for k in partners[2:6]] == ["LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"]
    rot, pos = forward_kinematics(sk, motion.values)
    mrot, mpos = forward_kinematics(sk, mirrored.values)
    m = _reflection("X")
    np.testing.assert_allclose(mpos, pos[:, partners] @ m, atol=1e-9)
    np.testing.assert_allclose(mrot, m @ rot[:, partners] @ m, atol=1e-9)
    assert not np.allclose(mpos, pos, atol=1.0)          # it moved: not the identity


def test_mirroring_twice_gives_the_motion_back_exactly(rng):
    motion = _random_motion(_skeleton(), rng)
    assert np.array_equal(mirror_motion(mirror_motion(motion)).values, motion.values)


def test_the_lateral_axis_is_found_from_the_skeleton(rng):
    """A body whose left lies along +Z (offsets turned about Y) mirrors through the XY plane."""
    turn = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float)       # (x, y, z) -> (z, y, -x)
    sk = _skeleton(turn=turn)
    assert lateral_axis(sk) == "Z" and lateral_axis(_skeleton()) == "X"
    motion = _random_motion(sk, rng)
    _, pos = forward_kinematics(sk, motion.values)
    _, mpos = forward_kinematics(sk, mirror_motion(motion).values)
    np.testing.assert_allclose(mpos, pos[:, mirror_partners(sk)] @ _reflection("Z"), atol=1e-9)
    wrong = mirror_motion(motion, axis="X").values
    assert not np.allclose(forward_kinematics(sk, wrong)[1], mpos, atol=1.0)


@pytest.mark.parametrize("left, right", [
    ("LeftArm", "RightArm"), ("l_upperarm", "r_upperarm"), ("upperarm.L", "upperarm.R"),
    ("lShldr", "rShldr"), ("mixamorig:LeftArm", "mixamorig:RightArm"), ("LEFT_ARM", "RIGHT_ARM"),
    ("leftarm", "rightarm"), ("upperarm_l", "upperarm_r")])
def test_partners_are_found_under_every_naming(left, right):
    sk = _skeleton({"LeftArm": left, "RightArm": right})
    partners = mirror_partners(sk)
    assert sk.names[partners[sk.index(left)]] == right and sk.names[partners[sk.index(right)]] == left
    assert partners[sk.index("Head")] == sk.index("Head")


def test_a_skeleton_that_cannot_be_mirrored_is_refused(rng):
    with pytest.raises(BVHError, match="LeftHand.*other side"):
        mirror_motion(_random_motion(_skeleton({"RightHand": "Hand"}), rng))
    with pytest.raises(BVHError, match="different channels"):
        sk = _skeleton()
        channels = list(sk.channels)
        channels[sk.index("LeftHand")] = ("Zrotation", "Xrotation")
        mirror_motion(_random_motion(Skeleton(sk.names, sk.parents, sk.offsets, channels), rng))
    with pytest.raises(BVHError, match="different orders"):
        sk = _skeleton()
        channels = list(sk.channels)
        channels[sk.index("LeftHand")] = ("Zrotation", "Xrotation")
        channels[sk.index("RightHand")] = ("Xrotation", "Zrotation")
        mirror_motion(_random_motion(Skeleton(sk.names, sk.parents, sk.offsets, channels), rng))
    with pytest.raises(BVHError, match="X, Y or Z"):
        mirror_motion(_random_motion(_skeleton(), rng), axis="W")


def _angle_deg(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The angle of the rotation between each pair of rotation matrices."""
    trace = np.trace(np.swapaxes(x, -1, -2) @ y, axis1=-2, axis2=-1)
    return np.degrees(np.arccos(np.clip((trace - 1) / 2, -1, 1)))


def test_zeggs_own_mirror_is_matched():
    """ZEGGS ships take 001 mirrored by its own pipeline, on the same skeleton. Its spine's
    rotations and its hands' world rotations equal ours; its arms differ by a few degrees
    (its two arms differ in length, and it moves the arm so that the wrist lands nearer the
    reflected place), so the wrists lie within a few centimetres of ours."""
    original, theirs = (ZEGGS_MORE / f"001_Neutral_0{m}_x_1_0.bvh" for m in ("", "_mirror"))
    if not (original.is_file() and theirs.is_file()):
        pytest.skip(f"real data not available: {ZEGGS_MORE}")
    a, b = read_bvh(original), read_bvh(theirs)
    n = min(a.n_frames, b.n_frames)
    sk = a.skeleton
    ours = mirror_motion(a.with_values(a.values[:n]))
    rot, pos = forward_kinematics(sk, a.values[:n])
    my_rot, mine = forward_kinematics(sk, ours.values)
    their_rot, their = forward_kinematics(sk, b.values[:n])
    mine_local, _ = ours.local_transforms()
    their_local, _ = b.with_values(b.values[:n]).local_transforms()
    for joint in ("Hips", "Spine", "Spine1", "Spine2", "Spine3"):
        j = sk.index(joint)
        assert np.median(_angle_deg(mine_local[:, j], their_local[:, j])) < 0.2, joint
    for hand in ("RightHand", "LeftHand"):
        j = sk.index(hand)
        assert np.median(_angle_deg(my_rot[:, j], their_rot[:, j])) < 0.1, hand
        assert np.percentile(np.linalg.norm(mine[:, j] - their[:, j], axis=1), 95) < 4.0, hand
    head = sk.index("Head")
    np.testing.assert_allclose(mine[:, head], pos[:, head] @ _reflection("X"), atol=1e-6)


@pytest.mark.parametrize("stem", ["001_Neutral_0_x_1_0", "067_Speech_2_x_1_0", "my_take", "take", "a_b_c"])
def test_the_mirror_name_reads_back_as_the_takes_mirror(stem):
    assert mirrored_stem(mirror_stem(stem)) == stem
    assert mirror_stem("001_Neutral_0_x_1_0") == "001_Neutral_0_mirror_x_1_0"


def test_the_command_writes_a_mirror_the_corpus_pairs_with_its_take(tmp_path, capsys):
    data = tmp_path / "data"
    _write_pair(data, "take1", seed=1)
    assert main(["mirror", str(data / "take1.bvh")]) == 0
    out = capsys.readouterr().out
    assert "take1_mirror.bvh" in out and "take1_mirror.wav" in out
    assert (data / "take1_mirror.wav").read_bytes() == (data / "take1.wav").read_bytes()
    original, mirrored = read_bvh(data / "take1.bvh"), read_bvh(data / "take1_mirror.bvh")
    np.testing.assert_allclose(mirrored.values, mirror_motion(original).values, atol=1e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        takes = {t.name: t for t in find_takes([data])}
    assert takes["take1_mirror"].mirror_of == "take1" and takes["take1"].mirror_of is None
    target = tmp_path / "elsewhere.bvh"
    assert main(["mirror", str(data / "take1.bvh"), "-o", str(target), "--no-speech"]) == 0
    assert target.is_file() and not target.with_suffix(".wav").exists()


def test_a_failed_speech_copy_leaves_an_earlier_mirror_whole(tmp_path, capsys):
    data = tmp_path / "data"
    _write_pair(data, "take1", seed=1)
    earlier = b"an earlier mirror"
    (data / "take1_mirror.bvh").write_bytes(earlier)
    (data / "take1_mirror.wav").mkdir()                 # the speech cannot be written there
    assert main(["mirror", str(data / "take1.bvh")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "take1_mirror.wav" in err, err
    assert (data / "take1_mirror.bvh").read_bytes() == earlier
    assert sorted(p.name for p in data.iterdir()) == ["take1.bvh", "take1.wav", "take1_mirror.bvh", "take1_mirror.wav"]


def test_the_command_refuses_what_it_cannot_mirror(tmp_path, capsys):
    one_sided = tmp_path / "one_sided.bvh"
    write_bvh(one_sided, _random_motion(_skeleton({"RightHand": "Hand"}), np.random.default_rng(0)))
    sf.write(tmp_path / "one_sided.wav", np.zeros(1600), 16000)
    text = tmp_path / "notes.txt"
    text.write_text("no motion")
    for argv, named in ((["mirror", one_sided], one_sided), (["mirror", tmp_path / "gone.bvh"], "gone.bvh"),
                        (["mirror", text], text), (["mirror", one_sided, "-o", one_sided], one_sided),
                        (["mirror", one_sided, "-o", tmp_path / "m.txt"], "m.txt")):
        before = sorted(p.name for p in tmp_path.iterdir())
        rc = main([str(a) for a in argv])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and err.startswith("error: ") and str(named) in err, err
        assert sorted(p.name for p in tmp_path.iterdir()) == before


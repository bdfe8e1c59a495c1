"""``gesturegen mirror TAKE.bvh [-o OUT.bvh]``: the take with left and right swapped, as training data.

The output is named so that a corpus reads it as the take's mirror
(``001_Neutral_0_x_1_0`` -> ``001_Neutral_0_mirror_x_1_0``, ``my_take`` -> ``my_take_mirror``),
and the take's speech is copied beside it under that name, so the pair trains at once.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("mirror", help="swap left and right in a take (BVH), doubling a style's training data",
                       description="Write the take performed with the other hand: every joint takes its "
                                   "partner's rotation reflected through the body's midplane, on the same "
                                   "skeleton. The output is named as the take's mirror, so `prepare` and "
                                   "`train` keep it in the take's split, and the take's speech (an audio file "
                                   "of the same stem beside it) is copied under the mirror's name.")
    p.add_argument("motion", help="the take's BVH file")
    p.add_argument("-o", "--output", help="the mirrored BVH (default: beside the take, named as its mirror: "
                                          "NNN_Style_K_mirror_... for ZEGGS names, else <stem>_mirror.bvh)")
    p.add_argument("--axis", choices=("X", "Y", "Z"), default=None,
                   help="the world axis across the body (default: found from where the limbs join the body)")
    p.add_argument("--no-speech", action="store_true", help="do not copy the take's speech beside the mirror")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .._atomic import atomic_path
    from ..audio.load import AUDIO_SUFFIXES
    from ..data.takes import mirror_stem
    from ..errors import BVHError, ConfigError
    from ..motion.bvh import read_bvh, write_bvh
    from ..motion.mirror import mirror_motion

    source = Path(args.motion)
    if not source.is_file():
        raise ConfigError(source, "motion file does not exist")
    if source.suffix.lower() != ".bvh":
        raise ConfigError(source, "mirror reads BVH motion; give a .bvh file")
    output = Path(args.output) if args.output else source.with_name(mirror_stem(source.stem) + ".bvh")
    if output.suffix.lower() != ".bvh":
        raise ConfigError(output, "the mirror is written as BVH; give a .bvh output")
    if output.resolve() == source.resolve():
        raise ConfigError(output, "is the take itself; give another output")
    speech = None if args.no_speech else next(
        (source.with_suffix(s) for s in AUDIO_SUFFIXES if source.with_suffix(s).is_file()), None)
    motion = read_bvh(source)
    try:
        mirrored = mirror_motion(motion, axis=args.axis)
    except BVHError as exc:
        raise BVHError(source, exc.message) from None
    if speech is None:
        write_bvh(output, mirrored)
    else:
        # the speech is copied first and renamed last, so that a failure of either write
        # leaves both outputs as they were (an earlier mirror stays whole)
        with atomic_path(output.with_suffix(speech.suffix)) as tmp:
            shutil.copyfile(speech, tmp)
            write_bvh(output, mirrored)
    print(f"{output}  ({mirrored.n_frames} frames, {motion.skeleton.n_joints} joints, mirrored)")
    if speech is not None:
        print(f"{output.with_suffix(speech.suffix)}  (its speech, copied)")
    return 0

"""Read and write BVH motion capture files.

Format (Biovision Hierarchy, as Blender's importer and exporter read and write it)::

    HIERARCHY
    ROOT Hips
    {
        OFFSET 0.0 87.0 0.0
        CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
        JOINT Spine
        {
            OFFSET 0.0 8.8 -2.1
            CHANNELS 3 Zrotation Yrotation Xrotation
            End Site
            {
                OFFSET 0.0 10.0 0.0
            }
        }
    }
    MOTION
    Frames: 2
    Frame Time: 0.0333333
    <one line per frame: every channel's value, in the order the CHANNELS lines list them>

The reader accepts any channel count and order per joint (position channels on any joint),
tabs or spaces, CRLF or LF line ends, a UTF-8 byte-order mark, numbers such as ``.0083333``
or ``1e-05``, joint names containing spaces, and trailing blank lines. Keywords are matched
case-insensitively; channel names are returned in their canonical spelling.

Anything else raises :class:`gesturegen.BVHError` naming the file, the line and what was
expected. The frame block is parsed in one call of :func:`numpy.loadtxt` (a C parser); only
when that fails is it re-read line by line, to say exactly where and why.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from .._atomic import atomic_open
from ..errors import BVHError, GestureGenError
from .types import VALID_CHANNELS, Motion, Skeleton

_CHANNEL_BY_LOWER = {c.lower(): c for c in VALID_CHANNELS}
_FRAMES_RE = re.compile(r"frames\s*:\s*(\S*)\s*$", re.IGNORECASE)
_FRAME_TIME_RE = re.compile(r"frame\s+time\s*:\s*(\S*)\s*$", re.IGNORECASE)
_SHOW_CHARS = 60  # how much of an offending line an error message quotes


def _is_count(token: str) -> bool:
    """A whole number written with ASCII digits (``str.isdigit`` also accepts e.g. '²')."""
    return token.isascii() and token.isdigit()


def _show(text: str) -> str:
    text = text.strip()
    return repr(text if len(text) <= _SHOW_CHARS else text[:_SHOW_CHARS] + "...")


class _Reader:
    """Non-blank header lines, one at a time, with their 1-based line numbers."""

    def __init__(self, lines: list[str], path):
        self.lines = lines
        self.path = path
        self.i = 0  # index of the next line to look at

    def error(self, lineno: int, message: str) -> BVHError:
        return BVHError(self.path, f"line {lineno}: {message}")

    def next(self, expected: str) -> tuple[int, list[str], str]:
        while self.i < len(self.lines):
            raw = self.lines[self.i]
            self.i += 1
            tokens = raw.split()
            if tokens:
                return self.i, tokens, raw
        raise self.error(len(self.lines), f"expected {expected}, got the end of the file")

    def expect_brace(self, brace: str) -> int:
        lineno, tokens, raw = self.next(f"'{brace}'")
        if tokens != [brace]:
            raise self.error(lineno, f"expected '{brace}', got {_show(raw)}")
        return lineno

    def expect_offset(self) -> np.ndarray:
        lineno, tokens, raw = self.next("'OFFSET x y z'")
        bad = f"expected 'OFFSET x y z' (three finite numbers), got {_show(raw)}"
        if tokens[0].upper() != "OFFSET" or len(tokens) != 4:
            raise self.error(lineno, bad)
        try:
            offset = np.array([float(t) for t in tokens[1:]])
        except ValueError:
            raise self.error(lineno, bad) from None
        if not np.all(np.isfinite(offset)):
            raise self.error(lineno, bad)
        return offset

    def expect_channels(self) -> tuple[str, ...]:
        lineno, tokens, raw = self.next("'CHANNELS n name...'")
        if tokens[0].upper() != "CHANNELS" or len(tokens) < 2 or not _is_count(tokens[1]):
            raise self.error(lineno, f"expected 'CHANNELS n name...', got {_show(raw)}")
        n = int(tokens[1])
        if len(tokens) != 2 + n:
            raise self.error(lineno, f"expected {n} channel names after 'CHANNELS {n}', "
                                     f"got {len(tokens) - 2}")
        channels = []
        for name in tokens[2:]:
            canonical = _CHANNEL_BY_LOWER.get(name.lower())
            if canonical is None:
                raise self.error(lineno, f"unknown channel {name!r}; expected one of "
                                         f"{', '.join(VALID_CHANNELS)}")
            if canonical in channels:
                raise self.error(lineno, f"channel {canonical} is listed twice; "
                                         "each channel may appear once per joint")
            channels.append(canonical)
        return tuple(channels)


def _joint_name(tokens: list[str]) -> str:
    """Everything after the ROOT/JOINT keyword, single-spaced (names may contain spaces)."""
    return " ".join(tokens[1:])


def _parse_hierarchy(reader: _Reader) -> Skeleton:
    lineno, tokens, raw = reader.next("'HIERARCHY'")
    if [t.upper() for t in tokens] != ["HIERARCHY"]:
        raise reader.error(lineno, f"expected 'HIERARCHY', got {_show(raw)}")
    lineno, tokens, raw = reader.next("'ROOT <name>'")
    if tokens[0].upper() != "ROOT" or len(tokens) < 2:
        raise reader.error(lineno, f"expected 'ROOT <name>', got {_show(raw)}")

    names: list[str] = []
    parents: list[int] = []
    offsets: list[np.ndarray] = []
    channels: list[tuple[str, ...]] = []
    end_sites: dict[int, np.ndarray] = {}
    first_line: dict[str, int] = {}
    stack: list[tuple[int, int]] = []  # (joint index, line of its '{')

    def begin_joint(name: str, lineno: int) -> None:
        if name in first_line:
            raise reader.error(lineno, f"duplicate joint name {name!r} (first defined at line "
                                       f"{first_line[name]}); joint names must be unique")
        first_line[name] = lineno
        parents.append(stack[-1][0] if stack else -1)
        names.append(name)
        open_line = reader.expect_brace("{")
        offsets.append(reader.expect_offset())
        channels.append(reader.expect_channels())
        stack.append((len(names) - 1, open_line))

    begin_joint(_joint_name(tokens), lineno)
    while stack:
        joint, open_line = stack[-1]
        lineno, tokens, raw = reader.next(
            f"'JOINT <name>', 'End Site' or '}}' closing joint {names[joint]!r} "
            f"(opened at line {open_line})")
        key = tokens[0].upper()
        if key == "JOINT" and len(tokens) >= 2:
            begin_joint(_joint_name(tokens), lineno)
        elif key == "END" and len(tokens) == 2 and tokens[1].upper() == "SITE":
            if joint in end_sites:
                raise reader.error(lineno, f"joint {names[joint]!r} has a second End Site; "
                                           "expected at most one")
            reader.expect_brace("{")
            end_sites[joint] = reader.expect_offset()
            reader.expect_brace("}")
        elif tokens == ["}"]:
            stack.pop()
        else:
            raise reader.error(lineno, f"expected 'JOINT <name>', 'End Site' or '}}' closing "
                                       f"joint {names[joint]!r} (opened at line {open_line}), "
                                       f"got {_show(raw)}")
    return Skeleton(names=names, parents=np.array(parents, dtype=int),
                    offsets=np.array(offsets, dtype=np.float64).reshape(-1, 3),
                    channels=channels, end_sites=end_sites)


def _parse_motion_header(reader: _Reader) -> tuple[int, float, int]:
    """'MOTION', 'Frames: N', 'Frame Time: x' -> (N, x, line number of 'Frames:')."""
    lineno, tokens, raw = reader.next("'MOTION'")
    if [t.upper() for t in tokens] != ["MOTION"]:
        raise reader.error(lineno, f"expected 'MOTION' after the hierarchy, got {_show(raw)}")
    lineno, tokens, raw = reader.next("'Frames: N'")
    match = _FRAMES_RE.match(raw.strip())
    if match is None or not _is_count(match.group(1)):
        raise reader.error(lineno, f"expected 'Frames: N' (a whole number), got {_show(raw)}")
    n_frames, frames_line = int(match.group(1)), lineno
    lineno, tokens, raw = reader.next("'Frame Time: seconds'")
    match = _FRAME_TIME_RE.match(raw.strip())
    bad = f"expected 'Frame Time: seconds' (a positive number), got {_show(raw)}"
    if match is None:
        raise reader.error(lineno, bad)
    try:
        frame_time = float(match.group(1))
    except ValueError:
        raise reader.error(lineno, bad) from None
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise reader.error(lineno, bad)
    return n_frames, frame_time, frames_line


def _diagnose_frames(reader: _Reader, lines: list[str], first: int, skeleton: Skeleton,
                     n_frames: int, detail: str) -> BVHError:
    """Find the first bad frame line (slow path, only after the fast parse failed)."""
    n_channels = skeleton.n_channels
    names = skeleton.channel_names
    for k, line in enumerate(lines):
        lineno = first + k + 1
        tokens = line.split()
        if not tokens:
            return reader.error(lineno, f"expected frame {k + 1} of {n_frames} "
                                        f"({n_channels} numbers), got a blank line")
        if len(tokens) != n_channels:
            return reader.error(lineno, f"expected {n_channels} values in frame {k + 1} "
                                        f"(one per channel), got {len(tokens)}")
        for c, token in enumerate(tokens):
            try:
                float(token)
            except ValueError:
                return reader.error(lineno, f"value {c + 1} of frame {k + 1} ({names[c]}) is "
                                            f"{_show(token)}; expected a number")
    return reader.error(first + 1, f"could not read the frame lines: {detail}")


def _parse_frames(reader: _Reader, skeleton: Skeleton, n_frames: int,
                  frames_line: int) -> np.ndarray:
    lines = reader.lines
    first = reader.i  # index of the first frame line
    last = len(lines)
    while last > first and not lines[last - 1].strip():
        last -= 1  # trailing blank lines are fine
    block = lines[first:last]
    if n_frames == 0:
        raise reader.error(frames_line, "the file has no frames ('Frames: 0'); "
                                        "a motion needs at least one frame")
    if len(block) < n_frames:
        raise reader.error(last, f"expected {n_frames} frame lines ('Frames: {n_frames}' at "
                                 f"line {frames_line}), got {len(block)} before the end of the file")
    if len(block) > n_frames:
        raise reader.error(first + n_frames + 1,
                           f"expected the end of the file after {n_frames} frame lines "
                           f"('Frames: {n_frames}' at line {frames_line}), got another line")
    n_channels = skeleton.n_channels
    try:
        values = np.loadtxt(block, dtype=np.float64, comments=None, ndmin=2)
        detail = f"got an array of shape {values.shape}"
    except (ValueError, TypeError, OverflowError) as exc:
        values, detail = None, str(exc)
    if values is None or values.shape != (n_frames, n_channels):
        raise _diagnose_frames(reader, block, first, skeleton, n_frames, detail)
    finite = np.isfinite(values)
    if not finite.all():
        k, c = (int(i) for i in np.argwhere(~finite)[0])
        raise reader.error(first + k + 1, f"value {c + 1} of frame {k + 1} "
                                          f"({skeleton.channel_names[c]}) is {values[k, c]}; "
                                          "expected a finite number")
    return values


def parse_bvh(data: bytes | str, *, path: str | os.PathLike | None = None) -> Motion:
    """Parse the text of a BVH file.

    Parameters
    ----------
    data : bytes or str
        The file's content (bytes must be UTF-8).
    path : str or os.PathLike, optional
        Named in error messages.

    Returns
    -------
    Motion

    Raises
    ------
    BVHError
        When the text is not a well-formed BVH file with at least one frame and one channel.
    """
    where = "<string>" if path is None else path
    if isinstance(data, bytes):
        nul = data.find(b"\x00")
        if nul >= 0:
            line = data.count(b"\n", 0, nul) + 1
            raise BVHError(where, f"line {line}: found a NUL byte (binary data); "
                                  "expected a text BVH file")
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            line = data.count(b"\n", 0, exc.start) + 1
            raise BVHError(where, f"line {line}: byte 0x{data[exc.start]:02x} is not UTF-8 "
                                  "text; expected a text BVH file") from None
    else:
        text = data.removeprefix("\ufeff")
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if not text.strip():
        raise BVHError(where, "the file is empty; expected a BVH file starting with 'HIERARCHY'")
    reader = _Reader(lines, where)
    skeleton = _parse_hierarchy(reader)
    if skeleton.n_channels == 0:
        raise BVHError(where, "no joint has any channel (every 'CHANNELS 0'); "
                              "expected at least one channel")
    n_frames, frame_time, frames_line = _parse_motion_header(reader)
    values = _parse_frames(reader, skeleton, n_frames, frames_line)
    return Motion(skeleton=skeleton, values=values, frame_time=frame_time)


def read_bvh(path: str | os.PathLike) -> Motion:
    """Read a BVH file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Motion
        ``skeleton`` (joints in file order, End Sites kept), ``values`` (n_frames,
        n_channels) float64 in file column order (positions in file units, rotations in
        degrees), ``frame_time`` in seconds.

    Raises
    ------
    BVHError
        When the file cannot be read or is not a well-formed BVH file (the message names the
        line and what was expected there).
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise BVHError(path, f"cannot read: {exc.strerror or exc}") from None
    return parse_bvh(data, path=path)


# ---------------------------------------------------------------------------------------
# Writing


def _check_skeleton(skeleton: Skeleton, where) -> None:
    n = skeleton.n_joints
    parents = np.asarray(skeleton.parents)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    if n == 0:
        raise BVHError(where, "cannot write a skeleton without joints")
    if parents.shape != (n,) or offsets.shape != (n, 3) or len(skeleton.channels) != n:
        raise BVHError(where, f"skeleton arrays disagree: {n} names, parents {parents.shape}, "
                              f"offsets {offsets.shape}, {len(skeleton.channels)} channel lists")
    if not np.all(np.isfinite(offsets)):
        raise BVHError(where, "skeleton offsets must be finite")
    seen = set()
    for name in skeleton.names:
        if not isinstance(name, str) or not name or name != " ".join(name.split()) or name in seen:
            raise BVHError(where, f"joint name {name!r} cannot be written: names must be unique "
                                  "and non-empty, with single spaces between words and no other "
                                  "white space")
        seen.add(name)
    for j, chans in enumerate(skeleton.channels):
        if any(c not in VALID_CHANNELS for c in chans) or len(set(chans)) != len(chans):
            raise BVHError(where, f"joint {skeleton.names[j]!r} has channels {tuple(chans)}; "
                                  f"expected distinct names from {', '.join(VALID_CHANNELS)}")
    # BVH lists joints depth-first: each joint's parent is on the path from the root to the
    # joint written just before it.
    if parents[0] != -1:
        raise BVHError(where, f"joint 0 ({skeleton.names[0]!r}) must be the root (parent -1)")
    path = [0]
    for j in range(1, n):
        p = int(parents[j])
        while path and path[-1] != p:
            path.pop()
        if not path:
            raise BVHError(where, f"joint {j} ({skeleton.names[j]!r}) has parent {p}; BVH needs "
                                  "one root and joints in depth-first order (parent before child, "
                                  "each subtree contiguous)")
        path.append(j)
    for j, off in skeleton.end_sites.items():
        if not (0 <= int(j) < n) or np.shape(off) != (3,) or not np.all(np.isfinite(off)):
            raise BVHError(where, f"End Site entry {j!r} -> {off!r}: expected a joint index and "
                                  "three finite numbers")


def format_bvh(motion: Motion, *, path: str | os.PathLike | None = None) -> str:
    """The text of a BVH file holding ``motion`` (tab indentation, Blender's layout).

    Numbers are written with Python's shortest round-trip representation, so reading the
    text back gives exactly the same float64 values.

    Raises
    ------
    BVHError
        When the motion cannot be written as BVH (inconsistent shapes, non-finite values,
        joints not in depth-first order, names that would not read back).
    """
    where = "<string>" if path is None else path
    skeleton = motion.skeleton
    _check_skeleton(skeleton, where)
    values = np.asarray(motion.values, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != skeleton.n_channels or values.shape[0] < 1:
        raise BVHError(where, f"motion values have shape {values.shape}; expected "
                              f"(n_frames >= 1, {skeleton.n_channels})")
    if not np.all(np.isfinite(values)):
        k, c = (int(i) for i in np.argwhere(~np.isfinite(values))[0])
        raise BVHError(where, f"value of {skeleton.channel_names[c]} in frame {k} is "
                              f"{values[k, c]}; expected finite numbers")
    frame_time = float(motion.frame_time)
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise BVHError(where, f"frame time {frame_time} s; expected a positive number")

    parents = np.asarray(skeleton.parents, dtype=int)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64).tolist()
    out = ["HIERARCHY"]
    depth = {-1: -1}

    def close_until(parent: int, open_joints: list[int]) -> None:
        while open_joints and open_joints[-1] != parent:
            close(open_joints.pop())

    def close(j: int) -> None:
        ind = "\t" * depth[j]
        if j in skeleton.end_sites:
            x, y, z = np.asarray(skeleton.end_sites[j], dtype=np.float64).tolist()
            out.extend([f"{ind}\tEnd Site", f"{ind}\t{{", f"{ind}\t\tOFFSET {x!r} {y!r} {z!r}",
                        f"{ind}\t}}"])
        out.append(f"{ind}}}")

    open_joints: list[int] = []
    for j, name in enumerate(skeleton.names):
        p = int(parents[j])
        close_until(p, open_joints)
        depth[j] = depth[p] + 1
        ind = "\t" * depth[j]
        x, y, z = offsets[j]
        chans = skeleton.channels[j]
        out.extend([f"{ind}{'ROOT' if p < 0 else 'JOINT'} {name}", f"{ind}{{",
                    f"{ind}\tOFFSET {x!r} {y!r} {z!r}",
                    f"{ind}\tCHANNELS {len(chans)}{''.join(' ' + c for c in chans)}"])
        open_joints.append(j)
    close_until(-1, open_joints)
    out.extend(["MOTION", f"Frames: {values.shape[0]}", f"Frame Time: {frame_time!r}"])
    out.extend(_frame_lines(values))
    out.append("")
    return "\n".join(out)


def _frame_lines(values: np.ndarray) -> list[str]:
    """One line per frame, each value's shortest round-trip repr, separated by spaces.

    A generated motion holds most channels at the neutral pose, the same in every frame: those
    are formatted once (equal bits, so -0.0 stays apart from 0.0) and only the others per frame.
    """
    bits = values.view(np.int64)
    varying = np.flatnonzero((bits != bits[:1]).any(axis=0))
    # "%r" of a float is its repr; one %-format per line costs half of joining reprs
    if varying.size * 2 > values.shape[1]:
        template = " ".join(["%r"] * values.shape[1])
        return [template % tuple(row) for row in values.tolist()]
    first = [repr(v) for v in values[0].tolist()]
    cut = [-1, *varying.tolist(), values.shape[1]]
    fixed = [" ".join(first[a + 1:b]) for a, b in zip(cut[:-1], cut[1:])]       # text between varying columns
    template = _join_template(fixed)
    return [template % tuple(row) for row in values[:, varying].tolist()]


def _join_template(fixed: list[str]) -> str:
    """``fixed[0] %r fixed[1] %r ... fixed[-1]`` with single spaces, empty pieces left out."""
    parts = []
    for k, f in enumerate(fixed):
        if f:
            parts.append(f.replace("%", "%%"))
        if k < len(fixed) - 1:
            parts.append("%r")
    return " ".join(parts)


def write_bvh(path: str | os.PathLike, motion: Motion) -> None:
    """Write ``motion`` as a BVH file, atomically (a failure leaves no partial file behind
    and an existing file untouched).

    The layout follows what Blender's BVH importer reads: ``HIERARCHY``, ``ROOT``,
    ``JOINT``, ``End Site``, tab indentation, ``OFFSET``, ``CHANNELS n ...``, ``MOTION``,
    ``Frames: N``, ``Frame Time: x``, one line per frame.

    Parameters
    ----------
    path : str or os.PathLike
    motion : Motion

    Raises
    ------
    BVHError
        When the motion cannot be written as BVH or the file cannot be written.
    """
    text = format_bvh(motion, path=path)
    try:
        with atomic_open(path, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
    except GestureGenError as exc:
        raise BVHError(path, exc.message) from None
    except OSError as exc:
        raise BVHError(path, f"cannot write: {exc.strerror or exc}") from None

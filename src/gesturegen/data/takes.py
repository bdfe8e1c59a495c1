"""The takes of a corpus: which BVH files pair with which speech, their styles and mirrors.

A take is one recording: a motion file with the speech recorded with it (a paired take), or a
motion file alone (a motion-only take, which trains only what needs no speech). A motion file
is a BVH file or an SMPL-X ``.npz`` (BEAT2 / AMASS: ``poses``, ``trans``, ``mocap_frame_rate``;
:mod:`gesturegen.motion.smplx`), which preparation retargets onto the corpus's training
skeleton (docs/design "SMPL-X motion in"). docs/design ("Takes and styles") gives the rules
implemented here:

* inputs are folders (searched recursively) and motion files; a motion file pairs with the
  audio file of the same stem (``.wav``, ``.flac``, ``.ogg``, ``.mp3``) in its folder, or, in a
  folder, wherever the stem occurs once; a ``.bvh`` and an ``.npz`` of the same stem in one
  folder are one take, read from the BVH (the ``.npz`` is reported and skipped);
  ``--motion-only`` folders and files give motion-only takes;
* a take's **style** comes from a take map (:func:`read_take_map`), else from the ZEGGS name
  pattern ``NNN_Style_...`` (``067_Speech_2_x_1_0`` -> ``Speech``), else the map's default
  style (``"default"``);
* a take whose name holds ``_mirror_`` or ends in ``_mirror`` is the **mirror** of the take
  named without it (ZEGGS: ``001_Neutral_0_mirror_x_1_0`` mirrors ``001_Neutral_0_x_1_0``;
  ``gesturegen mirror`` writes ``my_take_mirror`` for ``my_take``), or of the take a map
  names; when that original is in the corpus the mirror follows its split.

A take map is a TOML file::

    default_style = "Calm"               # optional: takes the map and the name pattern miss

    [takes.001_Neutral_0_x_1_0]
    style = "Neutral"

    [takes.my_take_mirrored]
    style = "Neutral"
    mirror_of = "my_take"

    [takes.warm_up]
    motion_only = true                   # a BVH without speech (or whose speech is not used)

or a CSV file with a header row ``file,style,mirror_of,motion_only`` (``file`` and at least
one other column; empty cells say nothing). A take is named in a map by its stem, file name
or relative path, as in the interval files.
"""

from __future__ import annotations

import csv
import os
import re
import tomllib
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..audio.load import AUDIO_SUFFIXES
from ..errors import CorpusError
from .segments import names_recording

DEFAULT_STYLE = "default"
# Motion files a take can be read from: BVH, and SMPL-X axis-angle motion (BEAT2 .npz).
MOTION_SUFFIXES = (".bvh", ".npz")
_MOTION_FILES = "/".join(MOTION_SUFFIXES)
MIRROR_MARK = "_mirror_"
# ZEGGS take names: number, style, index, then the rest ("067_Speech_2_x_1_0")
ZEGGS_NAME = re.compile(r"^\d{3}_([A-Za-z]+)_\d+(?:_|$)")
_TRUE = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}
_MAP_KEYS = ("style", "mirror_of", "motion_only")


class PrepareWarning(UserWarning):
    """Something in the data folder that preparation worked around (unpaired file, trim)."""


def _warn(message: str) -> None:
    warnings.warn(message, PrepareWarning, stacklevel=3)


# ---------------------------------------------------------------------- names
def style_from_name(name: str) -> str | None:
    """The style in a ZEGGS take name (``067_Speech_2_x_1_0`` -> ``"Speech"``), else None."""
    m = ZEGGS_NAME.match(Path(name).name)
    return m.group(1) if m else None


def mirror_stem(stem: str) -> str:
    """The stem to give a take's mirror, which :func:`mirrored_stem` reads back: ZEGGS's own
    convention after a ZEGGS take's index (``001_Neutral_0_x_1_0`` ->
    ``001_Neutral_0_mirror_x_1_0``), else ``_mirror`` at the end (``my_take_mirror``)."""
    m = ZEGGS_NAME.match(stem)
    if m and m.end() < len(stem):
        return stem[:m.end()] + MIRROR_MARK[1:] + stem[m.end():]
    return stem + MIRROR_MARK.rstrip("_")


def mirrored_stem(stem: str) -> str | None:
    """The stem of the take a mirror's stem names (``a_mirror_b`` -> ``a_b``, ``a_mirror`` ->
    ``a``), else None."""
    if MIRROR_MARK in stem:
        return stem.replace(MIRROR_MARK, "_", 1)
    end = MIRROR_MARK.rstrip("_")
    return stem[:-len(end)] if stem.endswith(end) and len(stem) > len(end) else None


def _check_style(style, *, path, what: str) -> str:
    if not isinstance(style, str) or not style.strip() or style != style.strip() or "\n" in style:
        raise CorpusError(path, f"{what}: a style is a non-empty name without surrounding spaces, got {style!r}")
    return style


# ---------------------------------------------------------------------- take maps
@dataclass(frozen=True)
class TakeInfo:
    """What a take map says about one take (None: nothing)."""

    style: str | None = None
    mirror_of: str | None = None
    motion_only: bool | None = None


@dataclass(frozen=True)
class TakeMap:
    """A take map: per take name, a :class:`TakeInfo`; the style of takes it does not name."""

    entries: dict[str, TakeInfo] = field(default_factory=dict)
    default_style: str = DEFAULT_STYLE
    path: str | None = None          # the file, for messages

    def lookup(self, name: str) -> TakeInfo:
        """The entry naming take ``name`` (stem, file name or relative path), or an empty one."""
        hits = [k for k in self.entries if names_recording(k, name)]
        if len(hits) > 1:
            raise CorpusError(self.path or "takes", f"{', '.join(hits)} all name take {name!r}; name it once")
        return self.entries[hits[0]] if hits else TakeInfo()

    @classmethod
    def from_mapping(cls, d: Mapping, *, path=None, default_style: str | None = None) -> TakeMap:
        """A map from ``{take: {"style": ..., "mirror_of": ..., "motion_only": ...}}``."""
        where = path or "takes"
        entries = {}
        for name, info in d.items():
            if isinstance(info, TakeInfo):
                entries[str(name)] = info
                continue
            if not isinstance(info, Mapping):
                raise CorpusError(where, f"take {name!r}: expected a table of {', '.join(_MAP_KEYS)}, got {info!r}")
            unknown = [k for k in info if k not in _MAP_KEYS]
            if unknown:
                raise CorpusError(where, f"take {name!r}: unknown key(s) {', '.join(map(str, unknown))}; "
                                         f"a take has {', '.join(_MAP_KEYS)}")
            style = info.get("style")
            if style is not None:
                _check_style(style, path=where, what=f"take {name!r}")
            mirror = info.get("mirror_of")
            if mirror is not None and (not isinstance(mirror, str) or not mirror):
                raise CorpusError(where, f"take {name!r}: mirror_of must name a take, got {mirror!r}")
            motion_only = info.get("motion_only")
            if motion_only is not None and not isinstance(motion_only, bool):
                raise CorpusError(where, f"take {name!r}: motion_only must be true or false, got {motion_only!r}")
            if mirror is not None and names_recording(mirror, str(name)):
                raise CorpusError(where, f"take {name!r} cannot be a mirror of itself")
            entries[str(name)] = TakeInfo(style, mirror, motion_only)
        default = DEFAULT_STYLE if default_style is None else _check_style(default_style, path=where,
                                                                            what="default_style")
        return cls(entries, default, None if path is None else str(path))


def read_take_map(path: str | os.PathLike) -> TakeMap:
    """Read a take map (``.toml`` or ``.csv``, see the module docstring).

    Raises
    ------
    CorpusError
        Naming the file (and the line, for CSV) and what is wrong.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CorpusError(path, f"cannot read the take map ({exc})") from None
    suffix = path.suffix.lower()
    if suffix == ".toml":
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise CorpusError(path, f"not valid TOML ({exc})") from None
        unknown = [k for k in doc if k not in ("takes", "default_style")]
        if unknown:
            raise CorpusError(path, f"unknown key(s) {', '.join(unknown)}; a take map has default_style "
                                    "and [takes.NAME] tables")
        takes = doc.get("takes", {})
        if not isinstance(takes, dict):
            raise CorpusError(path, "takes must be tables: [takes.NAME] with style, mirror_of, motion_only")
        return TakeMap.from_mapping(takes, path=path, default_style=doc.get("default_style"))
    if suffix == ".csv":
        return TakeMap.from_mapping(_read_csv_map(path, text), path=path)
    raise CorpusError(path, "a take map is a .toml or .csv file")


def _read_csv_map(path: Path, text: str) -> dict[str, dict]:
    rows = [(i + 1, r) for i, r in enumerate(csv.reader(text.splitlines()))
            if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise CorpusError(path, "no takes in the file (expected a header file,style[,mirror_of][,motion_only])")
    header = [c.strip().lower() for c in rows[0][1]]
    if "file" not in header or not any(k in header for k in _MAP_KEYS):
        raise CorpusError(path, f"line {rows[0][0]}: expected a header row file,style[,mirror_of][,motion_only], "
                                f"got {','.join(header)}")
    unknown = [c for c in header if c not in ("file", *_MAP_KEYS)]
    if unknown:
        raise CorpusError(path, f"line {rows[0][0]}: unknown column(s) {', '.join(unknown)}")
    out: dict[str, dict] = {}
    for line, r in rows[1:]:
        r = [c.strip() for c in r]
        if len(r) > len(header):
            raise CorpusError(path, f"line {line}: {len(r)} fields for {len(header)} columns")
        cells = dict(zip(header, r + [""] * (len(header) - len(r))))
        name = cells.pop("file")
        if not name:
            raise CorpusError(path, f"line {line}: the file column is empty")
        if name in out:
            raise CorpusError(path, f"line {line}: take {name!r} is named twice")
        info: dict = {}
        if cells.get("style"):
            info["style"] = cells["style"]
        if cells.get("mirror_of"):
            info["mirror_of"] = cells["mirror_of"]
        if cells.get("motion_only"):
            word = cells["motion_only"].lower()
            if word not in _TRUE:
                raise CorpusError(path, f"line {line}: motion_only must be true/false (or 1/0), "
                                        f"got {cells['motion_only']!r}")
            info["motion_only"] = _TRUE[word]
        out[name] = info
    return out


# ---------------------------------------------------------------------- pairing
@dataclass(frozen=True)
class Pair:
    name: str          # recording name: the stem, or the relative path when stems repeat
    bvh: Path          # the motion file: a .bvh or an SMPL-X .npz
    audio: Path


@dataclass(frozen=True)
class Take:
    """One take of a corpus, as found on disk."""

    name: str                  # the stem, or a relative path when stems repeat
    bvh: Path                  # the motion file: a .bvh, or an SMPL-X .npz (retargeted when read)
    audio: Path | None         # None: motion-only
    style: str
    mirror_of: str | None      # the name of the take it mirrors, when that take is in the corpus

    @property
    def paired(self) -> bool:
        return self.audio is not None

    @property
    def smplx(self) -> bool:
        """Whether the motion is SMPL-X (an ``.npz``), not a BVH."""
        return is_smplx_file(self.bvh)


def is_smplx_file(path: str | os.PathLike) -> bool:
    """Whether a motion file is SMPL-X motion (``.npz``) rather than a BVH, by its suffix."""
    return Path(path).suffix.lower() == ".npz"


def _prefer_bvh(motions: list[Path]) -> list[Path]:
    """Motion files without a second one of the same stem in the same folder: where a
    ``.bvh`` and an ``.npz`` are both there, the BVH (the ``.npz`` is reported)."""
    bvh_keys = {(p.parent, p.stem) for p in motions if not is_smplx_file(p)}
    keep = []
    for p in motions:
        if is_smplx_file(p) and (p.parent, p.stem) in bvh_keys:
            _warn(f"{p}: a BVH of the same stem is beside it; the take is read from the BVH, this file skipped")
            continue
        keep.append(p)
    return keep


def _best_audio(candidates: list[Path]) -> Path:
    ranked = sorted(candidates, key=lambda p: AUDIO_SUFFIXES.index(p.suffix.lower()))
    for other in ranked[1:]:
        _warn(f"{other}: another audio file of the same recording ({ranked[0].name}) is used")
    return ranked[0]


def _scan_folder(root: Path) -> tuple[list[tuple[str, Path, Path]], list[tuple[Path, str]], int, int]:
    """Pairs (stem, motion file, audio) under ``root``, the unpaired motion files (with the
    warning they get when nothing claims them), and the numbers of motion and audio files.
    Audio files without a motion file are reported here."""
    files = sorted(p for p in root.rglob("*") if p.is_file())
    bvhs = _prefer_bvh([p for p in files if p.suffix.lower() in MOTION_SUFFIXES])
    audios = [p for p in files if p.suffix.lower() in AUDIO_SUFFIXES]
    by_stem: dict[str, tuple[list[Path], list[Path]]] = {}
    for p in bvhs:
        by_stem.setdefault(p.stem, ([], []))[0].append(p)
    for p in audios:
        by_stem.setdefault(p.stem, ([], []))[1].append(p)
    raw: list[tuple[str, Path, Path]] = []
    unpaired: list[tuple[Path, str]] = []
    for stem, (bs, aus) in sorted(by_stem.items()):
        if len(bs) == 1 and aus and len({a.parent for a in aus}) == 1:
            raw.append((stem, bs[0], _best_audio(aus)))    # e.g. bvh/x.bvh + wav/x.wav
            continue
        left = list(aus)                                   # several of a stem: pair per folder
        for b in bs:
            same = [a for a in left if a.parent == b.parent]
            if same:
                raw.append((stem, b, _best_audio(same)))
                left = [a for a in left if a.parent != b.parent]
            else:
                unpaired.append((b, f"{b}: no audio file ({'/'.join(AUDIO_SUFFIXES)}) of the same stem"
                                    f"{' in its folder' if aus else ''}; skipped"))
        for a in left:
            _warn(f"{a}: no motion file ({_MOTION_FILES}) of the same stem{' in its folder' if bs else ''}; skipped")
    return raw, unpaired, len(bvhs), len(audios)


def _no_pair_error(root: Path, n_bvh: int, n_audio: int) -> CorpusError:
    return CorpusError(root, f"no pair of motion ({_MOTION_FILES}) and {'/'.join(AUDIO_SUFFIXES)} files "
                             f"with the same stem ({n_bvh} motion, {n_audio} audio files found)")


def _check_folder(root: Path) -> None:
    if not root.exists():
        raise CorpusError(root, "data folder does not exist")
    if not root.is_dir():
        raise CorpusError(root, "not a folder; give the folder holding the paired .bvh (or .npz) and .wav files")


def _unique_names(found: list[tuple[Path, Path | None, Path]]) -> list[str]:
    """A name per take: its stem when no other take has it, else its path below its input
    folder (without suffix), else that path under the input folder's own name."""
    def counts(keys):
        c: dict[str, int] = {}
        for k in keys:
            c[k] = c.get(k, 0) + 1
        return c

    stems = [b.stem for b, _, _ in found]
    rel = [b.relative_to(root).with_suffix("").as_posix() for b, _, root in found]
    full = [f"{root.name}/{r}" for (_, _, root), r in zip(found, rel)]
    cs, cr, cf = counts(stems), counts(rel), counts(full)
    names = []
    for (b, _, _), s, r, f in zip(found, stems, rel, full):
        if cs[s] == 1:
            names.append(s)
        elif cr[r] == 1:
            names.append(r)
        elif cf[f] == 1:
            names.append(f)
        else:
            raise CorpusError(b, f"another take has the same name {f!r}; rename one of them")
    return names


def find_pairs(data_dir: str | os.PathLike) -> list[Pair]:
    """Pair every motion file (``.bvh``, SMPL-X ``.npz``) under ``data_dir`` with the audio file
    of the same stem.

    A stem found once as BVH and once as audio pairs wherever the two files lie; when a stem
    repeats, files pair within the same folder. Unpaired files are reported with
    :class:`PrepareWarning`; a folder without any pair raises :class:`CorpusError`.

    Returns
    -------
    list of Pair, sorted by name
    """
    root = Path(data_dir)
    _check_folder(root)
    raw, unpaired, n_bvh, n_audio = _scan_folder(root)
    for _, message in unpaired:
        _warn(message)
    if not raw:
        raise _no_pair_error(root, n_bvh, n_audio)
    names = _unique_names([(b, a, root) for _, b, a in raw])
    return sorted((Pair(n, b, a) for n, (_, b, a) in zip(names, raw)), key=lambda p: p.name)


def _as_paths(paths, what: str) -> list[Path]:
    if isinstance(paths, (str, os.PathLike)):
        return [Path(paths)]
    return [Path(p) for p in paths]


def _bvh_files(path: Path, *, what: str) -> list[Path]:
    """The motion files a ``--motion-only`` argument names (a folder: all of them, recursively)."""
    if not path.exists():
        raise CorpusError(path, f"{what} does not exist")
    if path.is_dir():
        found = _prefer_bvh(sorted(p for p in path.rglob("*")
                                   if p.is_file() and p.suffix.lower() in MOTION_SUFFIXES))
        if not found:
            raise CorpusError(path, f"no .bvh file (nor SMPL-X .npz) in the {what} folder")
        return found
    if path.suffix.lower() not in MOTION_SUFFIXES:
        raise CorpusError(path, f"not a .bvh file; {what} takes BVH (or SMPL-X .npz) files or folders of them")
    return [path]


def find_takes(inputs, *, motion_only: Iterable = (), take_map: TakeMap | None = None) -> list[Take]:
    """Every take of the inputs, with its speech (or none), style and mirror.

    Parameters
    ----------
    inputs : path or sequence of paths
        Folders of paired takes (searched recursively, as :func:`find_pairs`) and motion files
        (``.bvh`` or SMPL-X ``.npz``, paired with the audio of the same stem beside them). An
        unpaired motion file is reported and skipped unless the take map marks it ``motion_only``.
    motion_only : sequence of paths
        Folders (every motion file under them) and motion files without speech.
    take_map : TakeMap, optional
        Styles, mirrors and motion-only takes by name (:func:`read_take_map`).

    Returns
    -------
    list of Take, sorted by name

    Raises
    ------
    CorpusError
        A missing input, a folder without any take, a file that is neither, a BVH given both
        with and without speech, or no take with speech at all.
    """
    take_map = TakeMap() if take_map is None else take_map
    inputs = _as_paths(inputs, "data")
    if not inputs:
        raise CorpusError("data", "give at least one folder or BVH file")
    found: list[tuple[Path, Path | None, Path]] = []      # (bvh, audio or None, its input folder)
    declared = []                                          # --motion-only BVHs
    for p in _as_paths(motion_only, "motion_only"):
        root = p if p.is_dir() else p.parent
        declared += [(b, None, root) for b in _bvh_files(p, what="--motion-only")]
    declared_paths = {b.resolve() for b, _, _ in declared}
    for p in inputs:
        if p.is_file() and p.suffix.lower() in MOTION_SUFFIXES:
            beside = [q for q in p.parent.iterdir()
                      if q.is_file() and q.stem == p.stem and q.suffix.lower() in AUDIO_SUFFIXES]
            if beside:
                found.append((p, _best_audio(beside), p.parent))
            elif take_map.lookup(p.stem).motion_only:
                found.append((p, None, p.parent))
            elif p.resolve() not in declared_paths:
                _warn(f"{p}: no audio file ({'/'.join(AUDIO_SUFFIXES)}) of the same stem beside it; skipped")
            continue
        if p.exists() and not p.is_dir():
            raise CorpusError(p, "not a folder or a .bvh file (or SMPL-X .npz); give folders of paired takes "
                                 "or motion files")
        _check_folder(p)
        raw, unpaired, n_bvh, n_audio = _scan_folder(p)
        claimed = [b for b, _ in unpaired if take_map.lookup(b.stem).motion_only]
        for b, message in unpaired:
            if b not in claimed and b.resolve() not in declared_paths:
                _warn(message)
        if not raw and not claimed:
            raise _no_pair_error(p, n_bvh, n_audio)
        found += [(b, a, p) for _, b, a in raw] + [(b, None, p) for b in claimed]

    by_path: dict[Path, tuple[Path, Path | None, Path]] = {}
    for b, a, root in found + declared:
        key = b.resolve()
        if key in by_path:
            if (by_path[key][1] is None) != (a is None) and (b, a, root) in declared:
                raise CorpusError(b, "given both as a take with speech and as --motion-only; give it once")
            continue                                       # the same file reached twice
        by_path[key] = (b, a, root)
    found = list(by_path.values())
    names = _unique_names(found)
    return _resolve(found, names, take_map, inputs)


def _resolve(found, names: list[str], take_map: TakeMap, inputs: list[Path]) -> list[Take]:
    """Apply the take map and the name rules: motion-only, style, mirror."""
    where = take_map.path or "takes"
    infos = [take_map.lookup(n) for n in names]
    for key in take_map.entries:
        if not any(names_recording(key, n) for n in names):
            _warn(f"{where}: names take {key!r}, which is not among the inputs")
    audio = []
    for (_, a, _), n, info in zip(found, names, infos):
        if info.motion_only is False and a is None:
            raise CorpusError(where, f"take {n!r}: motion_only = false, but it has no audio file of the same stem")
        audio.append(None if info.motion_only else a)
    if all(a is None for a in audio):
        raise CorpusError(inputs[0], "no take has speech: the speech-conditioned layer needs at least one "
                                     "BVH with the audio of the same stem")
    mirrors = []
    for (b, _, _), n, info in zip(found, names, infos):
        if info.mirror_of is not None:
            hits = [m for m in names if names_recording(info.mirror_of, m)]
            if not hits:
                _warn(f"{where}: take {n!r} is a mirror of {info.mirror_of!r}, which is not among the inputs; "
                      "it is an ordinary take")
            mirrors.append(hits[0] if hits else None)
            continue
        orig = mirrored_stem(b.stem)
        hits = [m for (ob, _, _), m in zip(found, names) if orig is not None and ob.stem == orig]
        near = [m for (ob, _, _), m in zip(found, names) if orig is not None and ob.stem == orig
                and ob.parent == b.parent]
        mirrors.append(near[0] if near else hits[0] if len(hits) == 1 else None)
    _check_mirror_cycles(names, mirrors, where)
    takes = [Take(n, b, a, info.style or style_from_name(n) or take_map.default_style, m)
             for (b, _, _), n, a, info, m in zip(found, names, audio, infos, mirrors)]
    return sorted(takes, key=lambda t: t.name)


def _check_mirror_cycles(names: list[str], mirrors: list[str | None], where) -> None:
    of = dict(zip(names, mirrors))
    for start in names:
        seen, n = [start], of[start]
        while n is not None:
            if n in seen:
                raise CorpusError(where, f"mirror_of makes a cycle: {' -> '.join(seen + [n])}")
            seen.append(n)
            n = of[n]

"""The trained product: the HFCRBM stack plus everything generation needs from the corpus.

A model is a folder with ``model.npz`` (arrays; read with ``allow_pickle=False``) and
``model.json`` (config, versions, arm space, label layout, styles, corpus summary, training
log). It carries the corpus's :class:`~gesturegen.data.armspace.ArmSpace` (normalisation
statistics, arm channel map, neutral pose, codec, smoothing threshold), its
:class:`~gesturegen.data.labels.LabelLayout` (label columns and styles), the preparation
config (prosody settings) and the pools generation draws correlation labels from: the
training frames' correlation parameters and prosody, row for row with each frame's style
(the paper's "pseudo-random" correlations, drawn where the training prosody of the chosen
style matches the new speech's).

Files of format version 1 (one style, the arm space's fields one by one) are still read:
the shipped default model is one.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .._folder import read_folder, write_folder
from .._version import __version__
from ..data.armspace import ARRAYS as ARM_ARRAYS
from ..data.armspace import ArmSpace, ArmSpaceFields
from ..data.labels import LabelLayout, unknown_style_message
from ..data.summary import motion_reference
from ..data.takes import DEFAULT_STYLE, style_from_name
from ..errors import ConfigError, ModelError
from ..motion.types import Skeleton
from .crbm import CRBM
from .crbm import PARAM_NAMES as CRBM_PARAMS
from .fcrbm import FCRBM
from .fcrbm import PARAM_NAMES as FCRBM_PARAMS
from .hfcrbm import HFCRBM

FORMAT = "gesturegen-model"
FORMAT_VERSION = 2        # 2: the arm space and label layout as objects, styles, per-frame pool styles
READABLE_VERSIONS = (1, 2)
_POOL_ARRAYS = ("correlations", "prosody", "pool_style")


# Generation writes at most this frame rate by default, interpolating a slower model up to its
# capture's rate (GestureModel.output_fps).
OUTPUT_FPS = 30.0


class GestureModel(ArmSpaceFields):
    """A trained HFCRBM with the corpus facts generation needs.

    Attributes
    ----------
    stack : HFCRBM
    fps : float
        Model frame rate.
    arm_space : ArmSpace
        Skeleton, arm channels, neutral pose, z-score statistics, codec, wrist joints and the
        smoothing threshold (:class:`~gesturegen.data.armspace.ArmSpace`). Its fields are also
        read through properties of the same names (``model.channel_index``, ``model.mean``,
        ``model.normalise(...)``, …; :class:`~gesturegen.data.armspace.ArmSpaceFields`).
    label_layout : LabelLayout
        The label columns (:class:`~gesturegen.data.labels.LabelLayout`); its ``styles`` are
        the model's.
    correlations : np.ndarray [shape=(N, n_correlations), float32]
        The training frames' correlation parameters, for sampling at generation.
    prosody : np.ndarray [shape=(N, n_tracks), float32] or None
        The same frames' prosody (pitch', intensity'), row for row, so that generation can
        draw the correlations of training stretches whose prosody matches the new speech's
        (None in models saved before it was stored: they draw uniformly).
    pool_style : np.ndarray [shape=(N,), int64]
        The same frames' style, as an index into :attr:`styles`: generation draws only from
        the chosen style's frames.
    styles : tuple of str
        The styles the model knows, at least one (a one-style model has no style columns and
        behaves as the paper's; its one name is the style of its training takes).
    default_style : str
        The style generation uses when none is asked for: the one with the most paired
        training frames.
    corpus_config : dict
        The corpus preparation settings (includes the prosody config).
    corpus_summary : dict
        Training frames and seconds, per take (style, speech, mirror, seconds kept).
    train_config : dict
        The resolved :class:`~gesturegen.models.config.TrainConfig` as a dict.
    training : dict
        Seed, per-epoch reconstruction errors per layer, seconds.
    version : str
        gesturegen version that trained the model.
    """

    def __init__(self, stack: HFCRBM, *, fps: float, arm_space: ArmSpace, label_layout: LabelLayout,
                 correlations, prosody=None, pool_style=None, default_style: str | None = None,
                 corpus_config: dict | None = None, corpus_summary: dict | None = None,
                 train_config: dict | None = None, training: dict | None = None, version: str | None = None):
        self.stack = stack
        self.fps = float(fps)
        self.arm_space = arm_space
        if not label_layout.styles:       # a hand-made layout: one style, named as a take without one
            label_layout = LabelLayout(label_layout.window, styles=(DEFAULT_STYLE,), tracks=label_layout.tracks,
                                       correlation_names=label_layout.correlation_names)
        self.label_layout = label_layout
        n_corr, n_tracks = len(label_layout.correlation_names), len(label_layout.tracks)
        self.correlations = np.asarray(correlations, dtype=np.float32).reshape(-1, n_corr)
        self.prosody = None if prosody is None else np.asarray(prosody, dtype=np.float32).reshape(-1, n_tracks)
        n = self.correlations.shape[0]
        if self.prosody is not None and self.prosody.shape[0] != n:
            raise ValueError(f"{self.prosody.shape[0]} prosody rows for {n} correlation rows")
        self.pool_style = (np.zeros(n, dtype=np.int64) if pool_style is None
                           else np.asarray(pool_style).astype(np.int64).reshape(-1))
        if self.pool_style.shape != (n,) or np.any(self.pool_style < 0) \
                or np.any(self.pool_style >= len(self.styles)):
            raise ValueError(f"pool styles must be {n} indices into the {len(self.styles)} styles")
        if default_style is None:
            counts = np.bincount(self.pool_style, minlength=len(self.styles))
            default_style = self.styles[int(np.argmax(counts))]      # ties: the first style
        if default_style not in self.styles:
            raise ValueError(f"default style {default_style!r} is not one of {', '.join(self.styles)}")
        self.default_style = str(default_style)
        self.corpus_config = dict(corpus_config or {})
        self.corpus_summary = dict(corpus_summary or {})
        self.train_config = dict(train_config or {})
        self.training = dict(training or {})
        self.version = __version__ if version is None else str(version)
        if arm_space.n_features != stack.n_channels:
            raise ValueError(f"the arm space has {arm_space.n_features} features, the model "
                             f"{stack.n_channels} channels")
        if label_layout.n_columns != stack.n_labels:
            raise ValueError(f"the label layout has {label_layout.n_columns} columns, the model "
                             f"{stack.n_labels} labels")

    @classmethod
    def from_corpus(cls, stack: HFCRBM, corpus, *, train_config: dict | None = None,
                    training: dict | None = None) -> GestureModel:
        """Attach the facts of the training ``corpus`` (a :class:`~gesturegen.data.corpus.Corpus`):
        its arm space, label layout, and the pools of its paired training frames."""
        layout = corpus.label_layout
        styles = layout.styles or (DEFAULT_STYLE,)
        train, paired = corpus.train_segments(), corpus.train_segments(paired=True)
        style_of = {r.stem: r.style for r in corpus.recordings}
        index = {st: i for i, st in enumerate(styles)}
        if paired:
            corr = np.concatenate([layout.correlations(s.labels) for s in paired])
            pros = np.concatenate([layout.centres(s.labels) for s in paired])      # pitch'[t], intensity'[t]
            pool_style = np.concatenate([np.full(s.n_frames, index.get(style_of.get(s.recording), 0))
                                         for s in paired])
        else:
            corr = np.zeros((0, len(layout.correlation_names)), np.float32)
            pros = np.zeros((0, len(layout.tracks)), np.float32)
            pool_style = np.zeros(0, np.int64)
        kept = {}
        for s in train:
            kept[s.recording] = kept.get(s.recording, 0) + s.n_frames
        summary = {
            "n_train_segments": len(train),
            "n_train_frames": int(sum(s.n_frames for s in train)),
            "train_seconds": float(sum(s.n_frames for s in train) / corpus.fps),
            "paired_train_seconds": float(sum(s.n_frames for s in paired) / corpus.fps),
            "n_holdout_segments": len(corpus.holdout_segments()),
            "recordings": [r.stem for r in corpus.recordings],
            "takes": [{"name": r.stem, "style": r.style, "speech": r.paired, "mirror_of": r.mirror_of,
                       "train_seconds": kept.get(r.stem, 0) / corpus.fps, "holdout_seconds": r.seconds_holdout}
                      for r in corpus.recordings],
            "n_channels": len(corpus.channel_index),
            "n_labels": int(corpus.n_labels),
            "styles": list(styles),
            "motion_reference": motion_reference(corpus),
        }
        default = corpus.default_style if corpus.default_style in styles else None
        return cls(stack, fps=corpus.fps, arm_space=corpus.arm_space, label_layout=layout, correlations=corr,
                   prosody=pros, pool_style=pool_style, default_style=default, corpus_config=corpus.config,
                   corpus_summary=summary, train_config=train_config, training=training)

    @property
    def output_fps(self) -> float:
        """The frame rate generation writes by default: the model's own, or, for a model that
        runs below ``OUTPUT_FPS`` (30, the usual animation rate), the rate of the motion it
        learned from (its lowest source rate) up to ``OUTPUT_FPS``: a 15 fps model of 30 fps
        capture writes 30 fps, a 30 fps model of 60 fps capture stays at 30."""
        rates = [float(v) for v in (self.corpus_config.get("source_fps") or {}).values()]
        return max(self.fps, min(min(rates), OUTPUT_FPS)) if rates else self.fps

    # ------------------------------------------------------------------ styles
    @property
    def styles(self) -> tuple[str, ...]:
        """The styles the model knows (sorted; at least one)."""
        return self.label_layout.styles

    def resolve_style(self, style: str | None = None, *, option: str = "style") -> str:
        """``style``, or the default style for None; ConfigError naming ``option`` and the known
        styles when the model does not know it."""
        if style is None:
            return self.default_style
        if style not in self.styles:
            raise ConfigError(option, unknown_style_message(style, self.styles))
        return str(style)

    def correlation_pool(self, style: str | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """The training correlations and prosody of one style's frames (the default style for
        None), in training order: what generation draws correlation labels from."""
        keep = self.pool_style == self.styles.index(self.resolve_style(style))
        if keep.all():
            return self.correlations, self.prosody
        return self.correlations[keep], None if self.prosody is None else self.prosody[keep]

    # ------------------------------------------------------------------ convenience
    @property
    def label_window(self) -> int:
        return self.label_layout.window

    @property
    def n_labels(self) -> int:
        return self.stack.n_labels

    @property
    def order(self) -> int:
        """Seed frames one generated frame depends on (bottom order + top order)."""
        return self.stack.context_frames

    def generate_normalised(self, seed: np.ndarray, labels: np.ndarray, **kwargs) -> np.ndarray:
        """The stack's generation core, :meth:`HFCRBM.generate` (normalised frames in and out),
        with shape checks that raise :class:`ModelError`."""
        labels = np.asarray(labels, dtype=np.float64)
        seed = np.asarray(seed, dtype=np.float64)
        if labels.ndim not in (2, 3) or labels.shape[-1] != self.n_labels:
            raise ModelError(None, f"labels must have shape (T, {self.n_labels}) or (B, T, {self.n_labels}), "
                                   f"got {labels.shape}")
        if seed.ndim not in (2, 3) or seed.shape[-1] != self.stack.n_channels or seed.shape[-2] < 1 \
                or (seed.ndim == 3 and (labels.ndim != 3 or seed.shape[0] != labels.shape[0])):
            raise ModelError(None, f"seed must have shape (S, {self.stack.n_channels}) or "
                                   f"(B, S, {self.stack.n_channels}) with S >= 1, got {seed.shape}")
        if not (np.all(np.isfinite(labels)) and np.all(np.isfinite(seed))):
            raise ModelError(None, "labels and seed must be finite (no NaN or inf)")
        return self.stack.generate(seed, labels, **kwargs)

    def __getattr__(self, name: str):
        # only reached for names the model does not have
        if name == "generate":
            raise AttributeError("a GestureModel does not generate by itself: generation is a step above the "
                                 "model; call gesturegen.generate(model, audio, ...)")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def describe(self) -> dict:
        """What the model is, as plain data (``gesturegen info MODEL_DIR``): sizes, styles,
        training data per take, training time."""
        c, f = self.stack.crbm, self.stack.fcrbm
        counts = np.bincount(self.pool_style, minlength=len(self.styles))
        return {"gesturegen_version": self.version, "fps": self.fps,
                "representation": self.codec.representation, "arm_features": self.stack.n_channels,
                "arm_joints": self.corpus_config.get("arm_joints", []),
                "skeleton_joints": self.skeleton.n_joints,
                "crbm": {"hidden": c.n_hidden, "order": c.order},
                "fcrbm": {"hidden": f.n_hidden, "order": f.order, "factors": f.factors},
                "labels": self.n_labels, "label_columns": self.label_layout.to_dict(),
                "styles": list(self.styles), "default_style": self.default_style,
                "style_seconds": {st: float(counts[i] / self.fps) for i, st in enumerate(self.styles)},
                "train_seconds": self.corpus_summary.get("train_seconds"),
                "takes": self.corpus_summary.get("takes", [{"name": r} for r in
                                                           self.corpus_summary.get("recordings", [])]),
                "training_seconds": self.training.get("seconds"), "training_seed": self.training.get("seed")}

    def __repr__(self) -> str:
        c, f = self.stack.crbm, self.stack.fcrbm
        return (f"GestureModel({self.stack.n_channels} arm features ({self.codec.representation}) at "
                f"{self.fps:g} fps, CRBM {c.n_hidden} hidden order {c.order}, FCRBM {f.n_hidden} hidden "
                f"order {f.order} {f.factors} factors, {self.n_labels} labels, styles {', '.join(self.styles)}, "
                f"{self.corpus_summary.get('train_seconds', float('nan')):.1f} s of training motion, "
                f"gesturegen {self.version})")

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike) -> Path:
        """Write the model folder atomically (``model.npz`` + ``model.json``)."""
        path = Path(path)
        arrays = {f"crbm_{k}": v for k, v in self.stack.crbm.params.items()}
        arrays.update({f"fcrbm_{k}": v for k, v in self.stack.fcrbm.params.items()})
        arrays.update(self.arm_space.arrays())
        arrays.update(correlations=self.correlations, pool_style=self.pool_style)
        if self.prosody is not None:
            arrays["prosody"] = self.prosody
        meta = {
            "format": FORMAT, "format_version": FORMAT_VERSION, "version": self.version,
            "fps": self.fps, "arm_space": self.arm_space.to_dict(), "label_layout": self.label_layout.to_dict(),
            "styles": list(self.styles), "default_style": self.default_style,
            "corpus_config": self.corpus_config,
            "corpus_summary": self.corpus_summary, "train_config": self.train_config,
            "training": self.training,
            "shapes": {k: list(np.shape(v)) for k, v in arrays.items()},
        }
        return write_folder(path, "model", meta, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> GestureModel:
        """Read a model folder written by :meth:`save`, or by a gesturegen writing format
        version 1 (no pickle); ModelError when it is not one."""
        meta, arrays = read_folder(path, "model", fmt=FORMAT, version=READABLE_VERSIONS, error=ModelError,
                                   what="model", remedy="train the model again with this gesturegen "
                                                        "(`gesturegen train CORPUS -o MODEL`)")
        npath = Path(path) / "model.npz"
        v1 = meta.get("format_version") == 1
        needed = ([f"crbm_{k}" for k in CRBM_PARAMS] + [f"fcrbm_{k}" for k in FCRBM_PARAMS] + list(ARM_ARRAYS)
                  + ["correlations"] + ([] if v1 else ["pool_style"]))
        missing = [k for k in needed if k not in arrays]
        if missing:
            raise ModelError(npath, f"arrays missing: {', '.join(missing)}; train the model again")
        for k, shape in (meta.get("shapes") or {}).items():
            if k in arrays and list(arrays[k].shape) != list(shape):
                raise ModelError(npath, f"array {k} has shape {arrays[k].shape}, model.json says {tuple(shape)}")
        for k in needed + (["prosody"] if "prosody" in arrays else []):
            a = arrays[k]
            if k in ("channel_index", "pool_style"):
                if a.dtype.kind not in "iu":
                    raise ModelError(npath, f"array {k} must hold integers")
            elif a.dtype.kind != "f" or not np.all(np.isfinite(a)):
                raise ModelError(npath, f"array {k} must hold finite floating-point values")
        try:
            crbm = CRBM({k: arrays[f"crbm_{k}"] for k in CRBM_PARAMS})
            fcrbm = FCRBM({k: arrays[f"fcrbm_{k}"] for k in FCRBM_PARAMS})
            stack = HFCRBM(crbm, fcrbm)
            if v1:
                arm_space, layout = _v1_arm_space(meta, arrays), _v1_layout(meta)
            else:
                arm_space = ArmSpace.from_saved(meta["arm_space"], arrays)
                layout = LabelLayout.from_dict(meta["label_layout"])
            return cls(stack, fps=meta["fps"], arm_space=arm_space, label_layout=layout,
                       correlations=arrays["correlations"], prosody=arrays.get("prosody"),
                       pool_style=arrays.get("pool_style"), default_style=meta.get("default_style"),
                       corpus_config=meta.get("corpus_config"), corpus_summary=meta.get("corpus_summary"),
                       train_config=meta.get("train_config"), training=meta.get("training"),
                       version=meta.get("version"))
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(path, f"model files are inconsistent ({exc}); train the model again") from None


def _v1_arm_space(meta: dict, arrays: dict) -> ArmSpace:
    """A format-1 model's arm space, from its fields one by one (Euler channels unless its
    corpus config names the representation)."""
    return ArmSpace(skeleton=Skeleton.from_dict(meta["skeleton"]), channel_index=arrays["channel_index"],
                    neutral_pose=arrays["neutral_pose"], mean=arrays["mean"], std=arrays["std"],
                    representation=(meta.get("corpus_config") or {}).get("representation", "euler"),
                    wrist_joints=tuple(meta["wrist_joints"]), max_wrist_accel=float(meta["max_wrist_accel"]))


def _v1_layout(meta: dict) -> LabelLayout:
    """A format-1 model's label layout: the paper's columns and one style, the one its
    training takes' names give (as a corpus prepared today would), else ``"default"``."""
    names = (meta.get("corpus_summary") or {}).get("recordings", [])
    found = {style_from_name(n) for n in names}
    style = found.pop() if len(found) == 1 and None not in found else DEFAULT_STYLE
    return LabelLayout(int(meta["label_window"]), styles=(style,))

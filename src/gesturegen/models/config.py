"""The training configuration: one typed config per layer, loadable from TOML and ``key=value``.

Defaults follow ``docs/design`` ("Model") and what a plain-numpy HFCRBM, written before
this package to check the paper's claim, found (``docs/design``): long training matters
most; the values chosen were measured on ZEGGS-sized data (``docs/model-selection.md``;
speed: ``benchmarks/bench_model.py``). Every field carries a comment saying what it is.

Example TOML::

    dtype = "float32"
    [crbm]
    epochs = 1000
    sparsity_cost = 0.0
    [fcrbm]
    factors = 200

and the same as overrides: ``--set crbm.epochs=1000 --set fcrbm.factors=200``.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from ..errors import ConfigError

DTYPES = ("float32", "float64")


@dataclass(frozen=True)
class CRBMConfig:
    """Bottom layer: Gaussian-visible CRBM (Taylor, Hinton & Roweis 2007) with sparsity."""

    # binary hidden units: the paper used 300; 150 followed the speech at least as well at half
    # the cost (docs/model-selection.md, "Bottom layer")
    n_hidden: int = 150
    order: int = 6                 # n: past frames conditioning visible and hidden units
    cd_k: int = 1                  # Gibbs steps of contrastive divergence (CD-k)
    # passes over the training frames: 200 for the shipped model's ~10 min of motion at 15 fps
    # (about 20 000 mini-batch steps; docs/model-selection.md, "Learning from every take")
    epochs: int = 200
    batch_size: int = 100          # frames per mini-batch (Taylor's mocap code uses 100)
    learning_rate: float = 1e-2    # step for W, B and the biases (per mini-batch mean gradient)
    learning_rate_ar: float = 1e-4  # much smaller step for A, so the hidden units, not the linear
    #                                 autoregression alone, explain the motion (docs/model-selection.md)
    momentum: float = 0.9          # momentum of all parameter updates
    weight_decay: float = 2e-4     # L2 on W, A, B only (never on biases), Hinton's guide §9
    init_std: float = 0.01         # std of the initial weights, Hinton's guide §8
    sparsity_target: float = 0.1   # p: desired mean activation of each hidden unit
    sparsity_cost: float = 0.0     # cost of the sparsity penalty; 0 switches it off (see module doc)
    sparsity_decay: float = 0.95   # lambda of the running mean q = lambda q + (1 - lambda) q_batch


@dataclass(frozen=True)
class FCRBMConfig:
    """Top layer: label-gated factored CRBM (Taylor & Hinton 2009) on the CRBM's hidden units."""

    n_hidden: int = 300            # binary hidden units (docs/design default)
    order: int = 6                 # m: past frames of the top layer's visible units
    factors: int = 200             # F: factors of each three-way interaction
    features: int = 100            # label -> feature map size (linear layer)
    cd_k: int = 1                  # Gibbs steps of contrastive divergence
    # passes over the paired training frames (the shipped model's ~4 min of speech at 15 fps)
    epochs: int = 400
    batch_size: int = 100          # frames per mini-batch
    learning_rate: float = 1e-3    # step for every parameter (1e-2 diverges on ZEGGS: three-way products)
    learning_rate_ar: float = 1e-3  # step for the past -> visible interaction (Ap, Av, Az)
    momentum: float = 0.9          # momentum of all parameter updates
    weight_decay: float = 2e-4     # L2 on weight matrices only (never on biases)
    init_std: float = 0.01         # std of the initial factor weights; label gains start ~N(0, 1)
    # self-fed histories (gesturegen.models.rollout): from epoch round(rollout_start_fraction x
    # epochs) on, a share rollout_share of the training frames (drawn anew every epoch) gets as
    # its history the model's own rollout_depth-pass predictions (rollout_gibbs_steps Gibbs
    # steps each, as in generation), recomputed every rollout_every epochs; the target stays the
    # real frame. rollout_depth = 0 is the paper's training (real histories only), the default
    # since the labels-first training below: with it the self-fed histories no longer helped
    # (docs/model-selection.md); 16 was the one-take model's setting.
    rollout_depth: int = 0
    rollout_share: float = 0.5
    rollout_start_fraction: float = 0.5   # of fcrbm.epochs (200 of the default 400), in [0, 1)
    rollout_every: int = 10
    rollout_gibbs_steps: int = 30
    # labels first (docs/model-selection.md): for the first label_first_fraction of the epochs
    # the interactions with the past (Ap, Av, Az, Bp, Bh, Bz) are held, with the past
    # projections Ap and Bp at zero, so the top layer first learns what the labels alone
    # explain of each frame; then the past joins in. 0 trains every interaction from the start
    # (the paper's training). Without it, the one-step objective is met by copying the
    # previous frame and the labels are left unused.
    label_first_fraction: float = 0.5

    @property
    def rollout_start(self) -> int:
        """The first epoch (0-based) trained on self-fed histories: ``round(fraction x epochs)``."""
        return int(round(self.rollout_start_fraction * self.epochs))

    @property
    def label_first_epochs(self) -> int:
        """Epochs (the first ones) in which the interactions with the past are held."""
        return int(round(self.label_first_fraction * self.epochs))


@dataclass(frozen=True)
class TrainConfig:
    """Everything ``gesturegen train`` needs besides the corpus."""

    crbm: CRBMConfig = field(default_factory=CRBMConfig)
    fcrbm: FCRBMConfig = field(default_factory=FCRBMConfig)
    dtype: str = "float32"         # arithmetic of training: "float32" (fast) or "float64"
    checkpoint_every: int = 50     # epochs between checkpoints (when a checkpoint folder is given)

    def __post_init__(self):
        _validate(self)

    def to_dict(self) -> dict:
        """A JSON/TOML-ready nested dict of every field (the resolved config)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict, *, source: str | os.PathLike | None = None) -> TrainConfig:
        """Build from a nested dict (unknown keys and bad values raise :class:`ConfigError`)."""
        if not isinstance(d, dict):
            raise ConfigError(source, "a config must be a table of settings")
        flat = {}
        for key, value in d.items():
            if isinstance(value, dict):
                for sub, v in value.items():
                    flat[f"{key}.{sub}"] = v
            else:
                flat[key] = value
        return cls().replace(flat, source=source)

    def replace(self, settings: dict, *, source: str | os.PathLike | None = None) -> TrainConfig:
        """A copy with dotted-key settings applied, e.g. ``{"crbm.epochs": 300}``.

        Values may be typed (from TOML) or strings (from ``--set``); strings are parsed to the
        field's type.
        """
        top = {f.name: getattr(self, f.name) for f in fields(self)}
        layers = {name: {f.name: getattr(top[name], f.name) for f in fields(top[name])}
                  for name in ("crbm", "fcrbm")}
        for key, value in settings.items():
            where = source if source is not None else key
            parts = str(key).split(".")
            if len(parts) == 2 and parts[0] in layers:
                layer_cls = type(top[parts[0]])
                ftypes = {f.name: f.type for f in fields(layer_cls)}
                if parts == ["fcrbm", "rollout_start"]:
                    raise ConfigError(where, "fcrbm.rollout_start (an epoch) is now fcrbm.rollout_start_fraction, "
                                             "a share of fcrbm.epochs: e.g. 0.5 starts half way")
                if parts[1] not in ftypes:
                    raise ConfigError(where, f"unknown setting {key!r}; {parts[0]} settings are "
                                             f"{', '.join(sorted(ftypes))}")
                layers[parts[0]][parts[1]] = _coerce(value, ftypes[parts[1]], key, where)
            elif len(parts) == 1 and parts[0] in top and parts[0] not in layers:
                ftype = {f.name: f.type for f in fields(self)}[parts[0]]
                top[parts[0]] = _coerce(value, ftype, key, where)
            else:
                known = ["crbm.*", "fcrbm.*"] + [f.name for f in fields(self) if f.name not in layers]
                raise ConfigError(where, f"unknown setting {key!r}; known: {', '.join(known)}")
        top["crbm"] = CRBMConfig(**layers["crbm"])
        top["fcrbm"] = FCRBMConfig(**layers["fcrbm"])
        try:
            return TrainConfig(**top)
        except ConfigError as exc:
            raise ConfigError(source if source is not None else exc.path, exc.message) from None


def _coerce(value, ftype, key: str, where):
    """Convert ``value`` to the field type named ``ftype`` ("int", "float", "str")."""
    name = ftype if isinstance(ftype, str) else ftype.__name__
    try:
        if name == "int":
            if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                raise ValueError
            return int(value) if not isinstance(value, str) else int(value.strip())
        if name == "float":
            if isinstance(value, bool):
                raise ValueError
            return float(value)
        if name == "str":
            return str(value).strip()
    except (TypeError, ValueError):
        pass
    raise ConfigError(where, f"{key} must be {'an' if name == 'int' else 'a'} {name}, got {value!r}")


def _validate(cfg: TrainConfig) -> None:
    """Raise ConfigError naming the first out-of-range field."""
    if cfg.dtype not in DTYPES:
        raise ConfigError("dtype", f"dtype must be one of {', '.join(DTYPES)}, got {cfg.dtype!r}")
    if cfg.checkpoint_every < 1:
        raise ConfigError("checkpoint_every", f"must be >= 1, got {cfg.checkpoint_every}")
    for layer in ("crbm", "fcrbm"):
        c = getattr(cfg, layer)
        positive = ["n_hidden", "order", "cd_k", "batch_size"] + (["factors", "features"] if layer == "fcrbm" else [])
        for name in positive:
            if getattr(c, name) < 1:
                raise ConfigError(f"{layer}.{name}", f"must be >= 1, got {getattr(c, name)}")
        if c.epochs < 0:
            raise ConfigError(f"{layer}.epochs", f"must be >= 0, got {c.epochs}")
        rates = ("learning_rate", "weight_decay", "init_std", "learning_rate_ar")
        for name in rates + (("sparsity_cost",) if layer == "crbm" else ()):
            v = getattr(c, name)
            if not (v >= 0 and v < float("inf")):
                raise ConfigError(f"{layer}.{name}", f"must be a finite number >= 0, got {v}")
        if layer == "fcrbm":
            if c.rollout_depth < 0:
                raise ConfigError("fcrbm.rollout_depth", f"must be >= 0, got {c.rollout_depth}")
            if not 0 <= c.label_first_fraction < 1:
                raise ConfigError("fcrbm.label_first_fraction", "must be in [0, 1) (a share of fcrbm.epochs), "
                                  f"got {c.label_first_fraction}")
            if not 0 <= c.rollout_start_fraction < 1:
                raise ConfigError("fcrbm.rollout_start_fraction", "must be in [0, 1) (a share of fcrbm.epochs; "
                                  f"0.5 = half way), got {c.rollout_start_fraction}")
            for name in ("rollout_every", "rollout_gibbs_steps"):
                if getattr(c, name) < 1:
                    raise ConfigError(f"fcrbm.{name}", f"must be >= 1, got {getattr(c, name)}")
            if not 0 <= c.rollout_share <= 1:
                raise ConfigError("fcrbm.rollout_share", f"must be in [0, 1], got {c.rollout_share}")
        if not 0 <= c.momentum < 1:
            raise ConfigError(f"{layer}.momentum", f"must be in [0, 1), got {c.momentum}")
        if layer == "crbm":
            if not 0 < c.sparsity_target < 1:
                raise ConfigError("crbm.sparsity_target", f"must be in (0, 1), got {c.sparsity_target}")
            if not 0 <= c.sparsity_decay < 1:
                raise ConfigError("crbm.sparsity_decay", f"must be in [0, 1), got {c.sparsity_decay}")


def parse_overrides(items: list[str] | tuple[str, ...]) -> dict:
    """``["crbm.epochs=300", ...]`` -> ``{"crbm.epochs": "300", ...}`` (ConfigError on bad items)."""
    out = {}
    for item in items:
        key, sep, value = str(item).partition("=")
        if not sep or not key.strip():
            raise ConfigError(item, "a setting must look like key=value, e.g. crbm.epochs=300")
        out[key.strip()] = value
    return out


def load_config(path: str | os.PathLike | None = None, *, overrides: dict | None = None) -> TrainConfig:
    """The defaults, updated from a TOML file and then from ``overrides`` (dotted keys)."""
    cfg = TrainConfig()
    if path is not None:
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ConfigError(path, "config file not found") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(path, f"not valid TOML ({exc})") from None
        cfg = TrainConfig.from_dict(data, source=path)
    if overrides:
        cfg = cfg.replace(overrides)
    return cfg

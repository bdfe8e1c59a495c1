"""What ``gesturegen info MODEL_DIR`` says about a trained model: sizes, styles, training data."""

from __future__ import annotations

import json
import os
from pathlib import Path

from .model import GestureModel
from .ranges import LIMIT_MARGIN


def model_info(path: str | os.PathLike) -> dict:
    """Read a model folder and describe it (:meth:`GestureModel.describe` plus ``"model"``).

    Raises
    ------
    ModelError
        When the folder is not a readable model.
    """
    info = _stages_where_they_act({"model": os.fspath(path), **GestureModel.load(path).describe()})
    encoder = _fgd_encoder(Path(path) / FGD_ENCODER_FOLDER / "encoder.json")
    if encoder:
        info["fgd_encoder"] = encoder
    return info


# The stages calibrated per style (GestureModel.describe's keys); a style with a model of its
# own is generated with that model's.
STYLE_STAGES = ("emphasis_scale", "variance_gain", "pause_pose", "pause_pace")


def _stages_where_they_act(info: dict) -> dict:
    """``info`` with each style's stages as generation applies them: for a style with a model
    of its own (``info["style_models"]``), that model's, not the shared model's."""
    for style, sub in info.get("style_models", {}).items():
        for key in STYLE_STAGES:
            stages = {st: v for st, v in (info.get(key) or {}).items() if st != style}
            if style in (sub.get(key) or {}):
                stages[style] = sub[key][style]
            info[key] = dict(sorted(stages.items()))
    return info


FGD_ENCODER_FOLDER = "fgd_encoder"    # the model's FGD encoder (gesturegen.evaluation.encoder) lives here


def _fgd_encoder(recipe_path: Path) -> dict | None:
    """What the model card says of the model's FGD encoder: its SHA-256 and recipe in brief,
    read from its JSON (loading and checking it is the evaluation's business); None without one."""
    try:
        recipe = json.loads(recipe_path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(recipe, dict) or "content_sha256" not in recipe:
        return None
    config = recipe.get("config") or {}
    return {"sha256": recipe["content_sha256"], "seed": recipe.get("seed"), "library": recipe.get("library"),
            "window_s": config.get("window_s"), "hidden": config.get("hidden"),
            "training_windows": recipe.get("training_windows")}


def format_model_info(info: dict) -> str:
    """The human-readable text ``gesturegen info MODEL_DIR`` prints for a :func:`model_info` dict."""
    c, f = info["crbm"], info["fcrbm"]
    styles = ", ".join(f"{s} ({info['style_seconds'].get(s, 0.0):.1f} s with speech)" for s in info["styles"])
    lines = [
        f"model       {info.get('model', '-')}",
        f"version     gesturegen {info['gesturegen_version']}",
        f"styles      {styles}; default {info['default_style']}",
        f"arms        {info['arm_features']} features ({info['representation']}) of "
        f"{', '.join(info['arm_joints']) or '-'}, at {info['fps']:g} fps; skeleton of {info['skeleton_joints']} joints",
        f"layers      CRBM {c['hidden']} hidden, order {c['order']}; FCRBM {f['hidden']} hidden, order "
        f"{f['order']}, {f['factors']} factors; {info['labels']} label columns",
    ]
    if info.get("emphasis_scale"):
        lines.append("emphasis    " + ", ".join(f"{st} x{v:g}" for st, v in info["emphasis_scale"].items())
                     + " (strength of the strokes per style, calibrated on the training speech)")
    if info.get("variance_gain"):
        def moved(g: dict) -> str:
            shift = g.get("shift_max", 0.0)
            return f" moved {g['shift_median']:.2f} (median) to {shift:.2f}" if shift > 0 else ""

        lines.append("variance    " + "; ".join(f"{st} x{g['min']:.2f}-{g['max']:.2f} (median {g['median']:.2f})"
                                               f"{moved(g)}" for st, g in info["variance_gain"].items())
                     + " (spread of the poses per style and how far their centre moved to the person's, in "
                       "normalised units; calibrated on the training speech)")
    if info.get("pause_pose"):
        rest = info.get("rest_higher_wrist")
        lines.append("pauses      " + ", ".join(f"{st} settles with the higher wrist at {p['higher_wrist']:.0f}"
                                                for st, p in info["pause_pose"].items())
                     + (f" (the shared rest pose: {rest:.0f})" if rest is not None else "")
                     + "; learned from the style's long pauses in the training speech")
    if info.get("pause_pace"):
        lines.append("pace        " + ", ".join(f"{st} x{v:g}" for st, v in info["pause_pace"].items())
                     + " of real time in quiet frames (the retiming per style, calibrated on the training speech)")
    if info.get("range_limit"):
        lines.append(f"range       kept: no arm feature goes more than {100 * LIMIT_MARGIN:g} % of its training range "
                     "beyond it")
    if info.get("train_seconds") is not None:
        lines.append(f"training    {info['train_seconds']:.1f} s of motion"
                     + (f", {info['training_seconds']:.0f} s to train" if info.get("training_seconds") else "")
                     + (f", seed {info['training_seed']}" if info.get("training_seed") is not None else ""))
    if info.get("fgd_encoder"):
        e = info["fgd_encoder"]
        lines.append(f"fgd encoder {FGD_ENCODER_FOLDER}/, SHA-256 {e['sha256']}: seed {e['seed']}, layers "
                     f"{'-'.join(str(h) for h in e.get('hidden') or [])}, {e['window_s']} s windows, "
                     f"{e['training_windows']} training windows ({e['library']}); gesturegen evaluate measures "
                     "FGD in it")
    for t in info.get("takes", []):
        if "style" in t:
            kind = "speech" if t.get("speech", True) else "motion only"
            mirror = f", mirror of {t['mirror_of']}" if t.get("mirror_of") else ""
            lines.append(f"  take      {t['name']}: {t['style']}, {kind}{mirror}, {t['train_seconds']:.1f} s trained, "
                         f"{t['holdout_seconds']:.1f} s held out")
        else:
            lines.append(f"  take      {t['name']}")
    for style, sub in info.get("style_models", {}).items():
        c, f = sub["crbm"], sub["fcrbm"]
        takes = ", ".join(t["name"] for t in sub.get("takes", [])) or "-"
        seconds = sub.get("train_seconds")
        lines.append(f"style model {style}: its own CRBM {c['hidden']} hidden, FCRBM {f['hidden']} hidden, "
                     f"{sub['representation']}"
                     + (f", {seconds:.1f} s of motion" if seconds is not None else "") + f" ({takes})")
    return "\n".join(lines)

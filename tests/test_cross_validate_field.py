"""scripts/cross_validate.py --field / --gen-variants: the fold's last model measured as the
field measures on the validation blocks, as generated and as each variant generates."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from _scripts import TINY_SETS, load_script
from _synthetic_pairs import _write_pair

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "cross_validate.py"


def _script():
    return load_script(SCRIPT, "cross_validate")


def test_a_variant_sets_every_styles_stroke_strength(styles_model):
    cv = _script()
    strong = cv.variant_model(styles_model, cv.parse_variant("emphasis=2.5"))
    assert len(styles_model.styles) == 2 and all(strong.emphasis_scale[s] == 2.5 for s in styles_model.styles)
    kept = cv.variant_model(styles_model, cv.parse_variant("smooth=off"))
    assert dict(kept.emphasis_scale) == dict(styles_model.emphasis_scale) != dict(strong.emphasis_scale)


def test_parse_variant():
    parse = _script().parse_variant
    assert parse("smooth=off") == {"name": "smooth=off", "smooth": False, "gibbs_steps": None, "limit": True,
                                   "spread": True, "emphasis": None}
    v = parse("gibbs=30,limit=off,spread=off,smooth=paper,emphasis=2.5")
    assert (v["gibbs_steps"], v["limit"], v["spread"], v["smooth"], v["emphasis"]) == (30, False, False, "paper", 2.5)
    for bad in ("gibbs=0", "gibbs=x", "smooth=maybe", "speed=off", "smooth", "emphasis=0", "emphasis=nan",
                "emphasis=loud"):
        with pytest.raises(ValueError):
            parse(bad)


def test_bad_variant_is_one_line_error(tmp_path, capsys):
    assert _script().main(["--data", str(tmp_path), "--field", "--gen-variants", "gibbs=0"]) == 2
    assert capsys.readouterr().err.startswith("error: --gen-variants:")


def test_field_measures_per_take_and_variant(tmp_path, capsys, monkeypatch):
    pytest.importorskip("sklearn")
    from gesturegen.evaluation import encoder as E

    small = E.EncoderConfig(hidden=(16, 4, 16), epochs=3, batch_size=8)   # the synthetic take is short
    full = E.train_encoder
    monkeypatch.setattr(E, "train_encoder", lambda corpus, seed=0: full(corpus, seed=seed, config=small))
    _write_pair(tmp_path / "data", "067_Speech_2_x_1_0", seed=1)
    out = tmp_path / "cv.json"
    assert _script().main(["--data", str(tmp_path / "data"), "--folds", "1", "--fold-s", "4", "--holdout-s", "2",
                           "--fps", "15", "--gen-seeds", "1", "--whole-takes", "--field",
                           "--gen-variants", "smooth=off", "gibbs=2,spread=off", "--json", str(out), *TINY_SETS]) == 0
    printed = capsys.readouterr().out
    (row,) = json.loads(out.read_text())["rows"]
    (take,) = row["field"]
    got = row["field"][take]
    assert {"generated", "smooth=off", "gibbs=2,spread=off", "mismatched", "segment_selection"} <= set(got)
    # the default variant is the row's own generation: the same synchrony
    assert math.isclose(got["generated"]["r"], row["per_take"][0]["r"], abs_tol=1e-9)
    for cond in ("generated", "smooth=off", "mismatched"):
        assert got[cond]["fid_k"] >= 0 and got[cond]["div_k"] >= 0 and -1 <= got[cond]["r"] <= 1
    # the smoothing stage keeps the wrists' acceleration within the training motion's largest,
    # and the same model without it reaches larger peaks (each column read from its own motion)
    assert 0 < got["generated"]["accel"] <= 1 + 1e-6
    assert got["smooth=off"]["accel"] > got["generated"]["accel"]
    assert all(np.isfinite(got[c]["accel"]) for c in ("original", "mismatched", "segment_selection"))
    assert len(row["encoder_sha256"]) == 64
    assert f"| {take} | smooth=off |" in printed

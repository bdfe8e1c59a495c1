"""One generation's options, checked once: what ``generation_options`` makes, how every entry
point takes it, and the command line's stage switches made from the stage list."""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path

import numpy as np
import pytest

from gesturegen.cli import build_parser
from gesturegen.errors import ConfigError
from gesturegen.generation import GenerationOptions, GestureStream, generate, generate_many, generation_options
from gesturegen.generation.stages import STAGES, SWITCHES, stage_settings

HELLO = Path(__file__).resolve().parents[1] / "examples" / "hello.wav"
# a set of options other than the defaults, to check that nothing is lost on the way
CHOSEN = dict(style="Speech", retime=False, emphasis=False, smooth="paper", gibbs_steps=3, correlation=0.4)


def _clip(seconds: float = 3.0):
    import soundfile as sf

    x, sr = sf.read(HELLO)
    return x[: int(seconds * sr)], sr


def test_the_options_are_frozen_and_hold_every_stage_in_the_lists_order(shipped_model):
    opts = generation_options(shipped_model, **CHOSEN)
    assert isinstance(opts, GenerationOptions) and opts.style == "Speech" and opts.gibbs_steps == 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.style = "Neutral"
    assert len(opts.stages.values) == len(STAGES)
    assert opts.stages["retime"] is None and opts.stages["emphasis"] is None      # switched off
    assert opts.stages["smooth"] == "paper" and opts.smooth == "paper"
    assert opts.stages["rest"] is not None                       # the shipped model has a rest pose
    assert opts.fps == shipped_model.output_fps
    # the style's own settings: its pose spread and pace, as its record holds them
    record = shipped_model.style_record("Speech")
    assert opts.stages["variance"] is record.variance_scaling
    np.testing.assert_array_equal(opts.stages["rest"].pose, record.rest_pose)
    back = pickle.loads(pickle.dumps(opts))                      # they travel to worker processes
    assert back.style == opts.style and back.stages["smooth"] == "paper"


@pytest.mark.parametrize("bad, option", [(dict(retime="yes"), "retime"), (dict(smooth="soft"), "smooth"),
                                         (dict(rest=1), "rest"), (dict(limit=None), "limit"),
                                         (dict(style="Shouting"), "style"), (dict(gibbs_steps=0), "gibbs_steps"),
                                         (dict(fps=0.5), "fps"), (dict(blur=True), "blur")])
def test_a_bad_option_is_refused_naming_it(shipped_model, bad, option):
    with pytest.raises(ConfigError) as info:
        generation_options(shipped_model, **bad)
    assert info.value.path == option


def test_generate_with_options_is_generate_with_the_keywords(shipped_model):
    x, sr = _clip()
    opts = generation_options(shipped_model, **CHOSEN)
    by_options = generate(shipped_model, x, sr=sr, seed=5, options=opts)
    by_keywords = generate(shipped_model, x, sr=sr, seed=5, **CHOSEN)
    np.testing.assert_array_equal(by_options.values, by_keywords.values)
    many = generate_many(shipped_model, [x, x[: sr]], sr=sr, seeds=[5, 6], options=opts, workers=1, batch=False)
    np.testing.assert_array_equal(many[0].values, by_keywords.values)
    assert not np.array_equal(by_options.values, generate(shipped_model, x, sr=sr, seed=5).values)
    with pytest.raises(ConfigError, match="either options or the keywords") as info:
        generate(shipped_model, x, sr=sr, options=opts, retime=False)
    assert info.value.path == "retime"
    with pytest.raises(ConfigError, match="GenerationOptions"):
        generate(shipped_model, x, sr=sr, options={"style": "Speech"})


def test_a_stream_with_options_is_a_stream_with_the_keywords(shipped_model):
    x, sr = _clip(2.0)
    live = dict(style="Speech", rest=False, smooth="paper", correlation="random")
    a = GestureStream(shipped_model, sr=sr, seed=2, options=generation_options(shipped_model, **live))
    b = GestureStream(shipped_model, sr=sr, seed=2, **live)
    out_a = np.concatenate([a.push(x[: sr]), a.push(x[sr:]), a.close()])
    out_b = np.concatenate([b.push(x), b.close()])
    np.testing.assert_array_equal(out_a, out_b)
    assert a.delay_s == b.delay_s
    # the smoothing's look-ahead is the stream's only stage delay: two frames fewer without it
    c = GestureStream(shipped_model, sr=sr, seed=2, style="Speech", smooth=False)
    assert a.delay_s - c.delay_s == pytest.approx(2 / a.fps)


def test_an_unknown_switch_of_the_stage_settings_is_refused(shipped_model):
    record = shipped_model.style_record()
    with pytest.raises(ConfigError, match="not a stage's option"):
        stage_settings(shipped_model, record, smoothing=False)


def _flags(parser, command: str) -> set[str]:
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {s for a in sub.choices[command]._actions for s in a.option_strings}


@pytest.mark.parametrize("command", ["generate", "evaluate-speech"])
def test_every_command_that_generates_offers_the_lists_switches(command):
    flags = {flag for switch in SWITCHES.values() for flag, _, _ in switch.flags}
    assert {"--no-retime", "--no-rest", "--no-smooth", "--paper-smoothing"} <= flags
    assert flags <= _flags(build_parser(), command)


def test_the_switches_parse_to_the_stages_values():
    args = build_parser().parse_args(["generate", "a.wav", "-o", "a.bvh", "--no-rest", "--paper-smoothing"])
    from gesturegen.cli._switches import stage_switches

    got = stage_switches(args)
    assert got == {"variance": True, "retime": True, "emphasis": True, "limit": True, "rest": False,
                   "smooth": "paper"}
    with pytest.raises(SystemExit):           # one stage's flags exclude each other
        build_parser().parse_args(["generate", "a.wav", "-o", "a.bvh", "--no-smooth", "--paper-smoothing"])


def test_a_stroke_strength_given_at_generation_replaces_every_styles_calibrated_one(shipped_model):
    """``emphasis=X`` is the model with every style's emphasis scale X, offline and live, bit for
    bit; a smaller strength moves the wrists less."""
    from gesturegen.evaluation import metrics as M

    x, sr = _clip(4.0)
    assert shipped_model.emphasis_scale["Speech"] != 1.4
    set_model = shipped_model.with_emphasis_scale({st: 1.4 for st in shipped_model.styles})
    for style in shipped_model.styles:
        a = generate(shipped_model, x, sr=sr, seed=3, style=style, emphasis=1.4)
        b = generate(set_model, x, sr=sr, seed=3, style=style)
        np.testing.assert_array_equal(a.values, b.values)
    live_a = GestureStream(shipped_model, sr=sr, seed=3, style="Speech", emphasis=1.4)
    live_b = GestureStream(set_model, sr=sr, seed=3, style="Speech")
    np.testing.assert_array_equal(np.concatenate([live_a.push(x), live_a.close()]),
                                  np.concatenate([live_b.push(x), live_b.close()]))

    wrists = shipped_model.arm_space.wrist_joints

    def speed(strength):
        motion = generate(shipped_model, x, sr=sr, seed=3, style="Speech", emphasis=strength)
        return float(M.wrist_speed(M.wrist_positions(motion, wrists), fps=motion.fps).mean())

    assert speed(0.8) < speed(shipped_model.emphasis_scale["Speech"])


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), "1.4", None])
def test_a_bad_stroke_strength_is_refused(shipped_model, bad):
    with pytest.raises(ConfigError) as info:
        generation_options(shipped_model, emphasis=bad)
    assert info.value.path == "emphasis"


def test_the_command_line_takes_a_stroke_strength(tmp_path, capsys):
    from gesturegen.cli import main
    from gesturegen.cli._switches import stage_switches

    args = build_parser().parse_args(["generate", "a.wav", "-o", "a.bvh", "--emphasis-scale", "1.4"])
    assert stage_switches(args)["emphasis"] == 1.4
    for argv in (["--emphasis-scale", "0"], ["--emphasis-scale", "soft"], ["--no-emphasis", "--emphasis-scale", "1"]):
        with pytest.raises(SystemExit) as stop:
            main(["generate", str(HELLO), "-o", str(tmp_path / "out.bvh"), *argv])
        err = capsys.readouterr().err
        assert stop.value.code == 2 and err.startswith("error: ") and err.count("\n") == 1, err
        assert not (tmp_path / "out.bvh").exists()

"""Many files at once with the shipped model: batches planned by length and independent of the
number of processes, a bad file failing alone, outputs written whole and once, the command
line's folders and manifests, and a Dask cluster (started here, several worker processes)
giving the same bytes as this machine, also when a worker is killed mid-run."""

from __future__ import annotations

import os
import pickle
import signal
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from threadpoolctl import threadpool_info

from gesturegen.audio.load import load_audio
from gesturegen.cli import main
from gesturegen.errors import AudioError, ConfigError, GestureGenError
from gesturegen.generation import generate, generate_many, generation_options, seed_frames
from gesturegen.generation.files import FileJob, FileOptions, find_speech, generate_files
from gesturegen.generation.generate import generate_batch
from gesturegen.generation.pool import map_batches, plan_batches
from gesturegen.models import GestureModel
from gesturegen.models.chains import ChainParams, run_chains
from gesturegen.motion.bvh import format_bvh
from gesturegen.motion.types import Motion

HELLO = Path(__file__).resolve().parents[1] / "examples" / "hello.wav"


@pytest.fixture(scope="module")
def model():
    from gesturegen.defaults import default_model_path

    return GestureModel.load(default_model_path())


@pytest.fixture(scope="module")
def pieces():
    """Five pieces of speech of 0.8-1.6 s (different lengths), at 16 kHz."""
    x, sr = load_audio(HELLO)
    lengths = (1.2, 0.8, 1.6, 1.0, 1.4)
    return [x[int(k * 1.7 * sr):int((k * 1.7 + s) * sr)] for k, s in enumerate(lengths)], sr


@pytest.fixture(scope="module")
def speech_dir(tmp_path_factory, pieces):
    """The pieces as WAV files, plus one file that is not audio."""
    d = tmp_path_factory.mktemp("speech")
    xs, sr = pieces
    for k, x in enumerate(xs):
        sf.write(d / f"line{k}.wav", x, sr, subtype="PCM_16")
    (d / "broken.wav").write_text("not a sound file")
    return d


def _options(model, **kw):
    return FileOptions(generation_options(model, gibbs_steps=30), **kw)


def _jobs(files, out: Path):
    return [FileJob(str(f), str(f), out / f"{Path(f).stem}.bvh") for f in files]


def test_the_plan_sorts_by_length_and_does_not_depend_on_the_workers():
    assert plan_batches([3.0, 1.0, 2.0, 1.0, 5.0], batch_size=2) == [[1, 3], [2, 0], [4]]
    assert plan_batches([], batch_size=4) == []
    assert plan_batches([1.0, 2.0], batch_size=1) == [[0], [1]]
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigError, match="batch_size"):
            plan_batches([1.0], batch_size=bad)


def test_many_utterances_give_the_same_motion_with_any_number_of_workers(model, pieces):
    xs, sr = pieces
    one = generate_many(model, xs, sr=sr, seeds=[3, 1, 4, 1, 5], batch_size=2, workers=1)
    two = generate_many(model, xs, sr=sr, seeds=[3, 1, 4, 1, 5], batch_size=2, workers=2)
    assert [m.n_frames for m in one] == [round(x.shape[0] / sr * model.output_fps) for x in xs]
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a.values, b.values)
    # one utterance per batch is exactly generate(), in any process
    single = generate_many(model, xs[:2], sr=sr, seeds=[3, 1], batch=False, workers=2)
    for x, s, m in zip(xs, (3, 1), single):
        np.testing.assert_array_equal(m.values, generate(model, x, sr=sr, seed=s).values)


def test_a_bad_utterance_fails_alone_and_leaves_its_batch_as_it_was(model, pieces, tmp_path):
    xs, sr = pieces
    paths = []
    for k in (0, 1, 2):
        paths.append(tmp_path / f"u{k}.wav")
        sf.write(paths[-1], xs[k], sr)
    broken = tmp_path / "broken.wav"
    broken.write_text("not audio")
    kw = dict(options=generation_options(model, gibbs_steps=30))
    good = generate_batch(model, [paths[0], paths[1], paths[2]], seeds=[0, 1, 2], **kw)
    bad = generate_batch(model, [paths[0], broken, paths[2]], seeds=[0, 1, 2], **kw)
    assert isinstance(bad[1], AudioError) and bad[1].path == str(broken)
    for k in (0, 2):                        # the others, bit for bit as in the batch without the failure
        np.testing.assert_array_equal(good[k].values, bad[k].values)
    with pytest.raises(AudioError, match="not a readable audio file") as info:
        generate_many(model, [paths[0], broken], workers=2, batch_size=1)
    assert info.value.path == str(broken)


def test_errors_cross_processes_whole():
    err = pickle.loads(pickle.dumps(AudioError("a.wav", "too short")))
    assert type(err) is AudioError and (err.path, err.message) == ("a.wav", "too short")
    assert str(err) == "a.wav: too short"
    assert pickle.loads(pickle.dumps(GestureGenError(None, "x"))).path is None


def _blas_threads(_model, batch, _options):
    return [max(d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas")] * len(batch)


def test_workers_run_one_blas_thread_and_results_come_back_in_batch_order():
    out = map_batches(_blas_threads, None, [[1], [2, 3], [4]], None, workers=2)
    assert out == [[1], [1, 1], [1]]
    seen = []
    assert map_batches(_blas_threads, None, [[1], [2]], None, workers=1, on_done=lambda i, r: seen.append(i)) \
        == [[1], [1]]
    assert seen == [0, 1]
    with pytest.raises(ConfigError, match="workers"):
        map_batches(_blas_threads, None, [[1]], None, workers=0)


def test_chain_params_made_once_give_the_same_frames(model):
    labels = np.random.default_rng(0).random((1, 20, model.n_labels))
    seed = seed_frames(model)[None]
    kw = dict(gibbs_steps=5, dtype=np.dtype("float32"), init_noise=0.01, mean_field_last=False)
    a = run_chains(model.stack, seed, labels, rngs=[np.random.default_rng(1)], **kw)
    b = run_chains(model.stack, seed, labels, rngs=[np.random.default_rng(1)],
                   params=ChainParams(model.stack, np.float32), **kw)
    np.testing.assert_array_equal(a, b)


def test_bvh_text_is_the_same_with_constant_channels_formatted_once(model):
    values = np.tile(model.neutral_pose, (4, 1))
    values[:, model.channel_index] = np.random.default_rng(0).normal(0, 30, (4, len(model.channel_index)))
    values[:2, 0], values[2:, 0] = 0.0, -0.0           # equal as numbers, not as text
    text = format_bvh(Motion(model.skeleton, values, 1 / 30))
    frames = text.rstrip("\n").split("\n")[-4:]
    assert frames == [" ".join(map(repr, row)) for row in values.tolist()]


def test_generate_files_writes_each_output_whole_and_reports_the_bad_one(model, speech_dir, tmp_path):
    files = find_speech([speech_dir])
    assert [f.name for f in files] == ["broken.wav"] + [f"line{k}.wav" for k in range(5)]
    outs = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        out.mkdir()
        seen = []
        results = generate_files(model, _jobs(files, out), options=_options(model), batch_size=2, workers=workers,
                                 on_result=seen.append)
        assert len(seen) == len(files)
        assert [r.error is not None for r in results] == [True] + [False] * 5
        assert "not a readable audio file" in results[0].error.message
        assert sorted(p.name for p in out.iterdir()) == [f"line{k}.bvh" for k in range(5)]   # no .part, no broken
        outs[workers] = {p.name: p.read_bytes() for p in out.iterdir()}
    assert outs[1] == outs[2]


def test_cli_takes_folders_and_manifests_and_writes_the_good_files(model, speech_dir, tmp_path, capsys):
    manifest = tmp_path / "lines.txt"
    relative = os.path.relpath(speech_dir / "line3.wav", tmp_path)      # relative to the manifest's folder
    manifest.write_text(f"# two lines\n{speech_dir / 'line1.wav'}\n\n{relative}\n")
    rc = main(["generate", str(manifest), "-o", str(tmp_path / "m"), "--quiet", "--workers", "2", "--batch-size", "1"])
    out, err = capsys.readouterr()
    assert rc == 0 and err == ""
    assert sorted(p.name for p in (tmp_path / "m").iterdir()) == ["line1.bvh", "line3.bvh"]
    assert "2 of 2 files generated" in out
    rc = main(["generate", str(speech_dir), "-o", str(tmp_path / "f"), "--quiet", "--batch-size", "1"])
    out, err = capsys.readouterr()
    assert rc == 2
    assert err.splitlines() == [f"error: {speech_dir / 'broken.wav'}: not a readable audio file "
                                "(Format not recognised.); expected WAV, FLAC, OGG or MP3"]
    assert (tmp_path / "f" / "line1.bvh").read_bytes() == (tmp_path / "m" / "line1.bvh").read_bytes()
    # one input: the options for many are refused; an empty manifest is an error
    assert main(["generate", str(speech_dir / "line1.wav"), "-o", str(tmp_path / "x.bvh"), "--workers", "2"]) == 2
    assert "applies to several inputs" in capsys.readouterr().err
    (tmp_path / "empty.txt").write_text("# nothing\n")
    assert main(["generate", str(tmp_path / "empty.txt"), "-o", str(tmp_path / "e")]) == 2
    assert capsys.readouterr().err.startswith(f"error: {tmp_path / 'empty.txt'}: the manifest lists no")


def test_cluster_without_dask_is_one_line_saying_what_to_install(speech_dir, tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)          # as if it were not installed
    rc = main(["generate", str(speech_dir / "line0.wav"), str(speech_dir / "line1.wav"), "-o", str(tmp_path / "c"),
               "--cluster", "tcp://127.0.0.1:1", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "pip install 'gesturegen[cluster]'" in err[0]
    assert not (tmp_path / "c").exists() or not any((tmp_path / "c").iterdir())


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=50) as lc, distributed.Client(lc) as client:
        yield client


def test_a_cluster_gives_the_bytes_of_this_machine_and_survives_a_lost_worker(model, speech_dir, tmp_path,
                                                                              cluster, monkeypatch):
    from gesturegen.generation import cluster as on_cluster

    files = find_speech([speech_dir])
    local = tmp_path / "local"
    local.mkdir()
    generate_files(model, _jobs(files, local), options=_options(model), batch_size=1, workers=1)
    expected = {p.name: p.read_bytes() for p in local.iterdir()}

    writes = []
    real_write = on_cluster.write_result
    monkeypatch.setattr(on_cluster, "write_result", lambda r: (writes.extend(r.outputs), real_write(r)))
    killed = []

    def kill_a_busy_worker(client):
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        if busy:
            pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, signal.SIGKILL)              # its nanny starts a new one
            killed.append(busy[0])

    for name, hook in (("plain", None), ("killed", kill_a_busy_worker)):
        out = tmp_path / name
        out.mkdir()
        writes.clear()
        results = on_cluster.generate_files_on_cluster(model, _jobs(files, out), address=cluster,
                                                       options=_options(model), batch_size=1, on_batch=hook)
        assert [Path(r.job.name).name for r in results if r.error is not None] == ["broken.wav"]
        assert {p.name: p.read_bytes() for p in out.iterdir()} == expected       # all there, byte-identical
        assert sorted(Path(p).name for p in writes) == sorted(expected)          # each written once
    assert killed, "no worker was busy when the first batch came back"

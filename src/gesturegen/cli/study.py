"""``gesturegen study build | serve | export | analyze``: the paper's ranking study with people.

::

    gesturegen study build CORPUS [--model MODEL] -o STUDY_DIR [--clips 14] [--clip-s 2..7] [--seed N]
    gesturegen study serve STUDY_DIR [--host 127.0.0.1] [--port 8000]
    gesturegen study export STUDY_DIR -o answers.csv
    gesturegen study analyze STUDY_DIR|answers.csv -o REPORT_DIR
"""

from __future__ import annotations

import argparse
import sys

from ..errors import ConfigError, StudyError


def _clip_range(text: str) -> tuple[float, float]:
    """'2..7', '2-7', '2,7' or '4' (seconds) -> (min, max), as ``evaluate --clip-s`` reads it."""
    from .evaluate import parse_clip_s

    try:
        return parse_clip_s(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(exc.message) from None


def register(sub) -> None:
    p = sub.add_parser("study", help="the paper's ranking study: build clips, serve the page, export, analyze",
                       description="Run the paper's human evaluation: participants rank original, "
                                   "generated and mismatched motion by how well it matches the speech.")
    s = p.add_subparsers(dest="study_command", metavar="STEP")
    s.required = True

    b = s.add_parser("build", help="render the study clips and write the manifest",
                     description="Render clips of held-out speech with the original, generated and "
                                 "mismatched motion side by side (positions balanced) into STUDY_DIR.")
    b.add_argument("corpus", metavar="CORPUS", help="prepared corpus folder (gesturegen prepare)")
    b.add_argument("--model", metavar="MODEL", help="trained model (gesturegen train); default: the shipped model")
    b.add_argument("-o", "--output", required=True, metavar="STUDY_DIR", help="new study folder")
    b.add_argument("--clips", type=int, default=14, help="number of clips (default 14, as the paper)")
    b.add_argument("--clip-s", type=_clip_range, default=(2.0, 7.0), metavar="MIN..MAX",
                   help="clip length range in seconds (default 2..7, as the paper)")
    b.add_argument("--seed", type=int, default=0, help="seed for clips, positions and orders (default 0)")
    b.set_defaults(func=run_build)

    v = s.add_parser("serve", help="serve the ranking page; answers go to STUDY_DIR/answers.sqlite",
                     description="Serve the local ranking page. Participants enter an id, rank each clip, "
                                 "and can resume later; every answer is stored at once.")
    v.add_argument("study", metavar="STUDY_DIR")
    v.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    v.add_argument("--port", type=int, default=8000, help="port (default 8000; 0 picks a free one)")
    v.set_defaults(func=run_serve)

    e = s.add_parser("export", help="write the answers as CSV", description="Write the stored answers, "
                     "conditions resolved from the manifest, as CSV.")
    e.add_argument("study", metavar="STUDY_DIR")
    e.add_argument("-o", "--output", required=True, metavar="answers.csv")
    e.set_defaults(func=run_export)

    a = s.add_parser("analyze", help="first ranks, scores, ANOVA/t-tests, Friedman/Wilcoxon, figure",
                     description="Analyse the answers: the paper's ANOVA and t-tests, Friedman and "
                                 "Wilcoxon signed-rank tests (Holm), effect sizes, a Fig. 6-like chart.")
    a.add_argument("source", metavar="STUDY_DIR|answers.csv")
    a.add_argument("-o", "--output", required=True, metavar="REPORT_DIR")
    a.set_defaults(func=run_analyze)


def run_build(args: argparse.Namespace) -> int:
    from ..study.build import build

    if args.clips < 1:
        raise StudyError("--clips", f"must be at least 1, not {args.clips}")
    from ..defaults import default_model_path

    model = args.model if args.model else default_model_path()
    out = build(args.corpus, model, args.output, n_clips=args.clips, clip_s=args.clip_s,
                seed=args.seed, progress=True)
    sys.stderr.write(f"wrote {out} ({args.clips} clips); run `gesturegen study serve {out}`\n")
    return 0


def run_serve(args: argparse.Namespace) -> int:
    from ..study.server import serve

    try:
        serve(args.study, host=args.host, port=args.port)
    except KeyboardInterrupt:
        sys.stderr.write("study: stopped\n")
    return 0


def run_export(args: argparse.Namespace) -> int:
    from ..study.store import export

    out = export(args.study, args.output)
    sys.stderr.write(f"wrote {out}\n")
    return 0


def run_analyze(args: argparse.Namespace) -> int:
    from ..study.analyze import analyze

    report = analyze(args.source, args.output)
    pc = report["per_condition"]
    summary = ", ".join(f"{c} {pc[c]['n_first']} first / score {pc[c]['score_total']}" for c in pc)
    sys.stderr.write(f"wrote {args.output}/report.md ({report['n_answers']} answers: {summary})\n")
    return 0

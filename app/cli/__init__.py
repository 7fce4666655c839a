"""`assist`: one command line for the whole product (subcommands below; `assist -h`).

One module per command group (`walks`, `synth`, `run`, `evaluate`, `models`, `profiles`), each
with its handlers and a `register_<command>(sub)` that declares its options; `common` holds the
shared argument types and error lines.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence

from app.cli import evaluate, models, profiles, run, synth, walks
from app.cli.common import USER_ERRORS, check_out, os_error_line
from config import SAMPLE_WALK

__all__ = ["SAMPLE_WALK", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="assist",
        description="Wearable RGB-D navigation aid: cameras, walks, segmentation and feedback.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run.register_run(sub)
    walks.register_cameras(sub)
    synth.register_synth(sub)
    synth.register_calibrate(sub)
    walks.register_walk(sub)
    run.register_record(sub)
    models.register_train(sub)
    models.register_teach(sub)
    evaluate.register_eval(sub)
    profiles.register_profile(sub)
    profiles.register_studio(sub)
    models.register_models(sub)
    models.register_export(sub)
    models.register_segment(sub)
    evaluate.register_bench(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    fn: Callable[[argparse.Namespace], int] = args.fn
    errors = USER_ERRORS
    if args.command in ("run", "export", "segment", "bench", "train", "eval", "teach", "profile"):
        from assist.data.datasets import DatasetError
        from assist.runtime import ModelError

        errors = (*USER_ERRORS, ModelError, DatasetError)
    if args.command == "studio":
        from app.studio.serve import StudioError

        errors = (*errors, StudioError)
    if args.command in ("train", "teach", "eval"):
        from assist.curbs import CurbTeacherError
        from assist.models.pretrained import PretrainedError
        from assist.teach import TeacherError

        errors = (*errors, PretrainedError, TeacherError, CurbTeacherError)
    try:
        check_out(getattr(args, "out", None))
        return fn(args)
    except errors as exc:
        print(f"assist: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path the user gave cannot be read or written
        logging.getLogger("assist").info("details", exc_info=True)
        print(f"assist: error: {os_error_line(exc)}", file=sys.stderr)
        return 2
    except UnicodeDecodeError as exc:
        logging.getLogger("assist").info("details", exc_info=True)
        print(f"assist: error: an input is not UTF-8 text ({exc.reason})", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("assist: interrupted", file=sys.stderr)
        return 130

"""`assist profile try|diff|new` and `assist studio`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.cli.common import count_arg, quiet_argument


def cmd_profile_try(args: argparse.Namespace) -> int:
    from app.profile_try import try_profile
    from feedback.profile import load_feedback_profile

    prof = load_feedback_profile(args.profile)
    res = try_profile(
        Path(args.walk),
        prof,
        Path(args.out),
        model=Path(args.model) if args.model else None,
        frames=args.frames,
        progress=not args.quiet,
    )
    for notice in res.notices:
        print(f"notice: {notice}", file=sys.stderr)
    s = res.stats
    print(
        f"{prof.name}: {s['cues']} cues in {s['duration_s']:.1f} s ({s['cues_per_minute']:.1f}/min), "
        f"longest silence {s['longest_silence_s']:.1f} s, {len(s['warnings'])} warnings; "
        f"wrote cues.jsonl, audio.wav, overlay.mp4, stats.json to {args.out}"
    )
    if args.play:
        from app.profile_try import play_wav

        why = play_wav(Path(args.out) / "audio.wav")
        if why:
            print(f"notice: {why}", file=sys.stderr)
    return 0


def cmd_profile_diff(args: argparse.Namespace) -> int:
    from app.profile_try import diff_rows, try_profile
    from feedback.profile import load_feedback_profile

    out = Path(args.out)
    rows = []
    for name in (args.a, args.b):
        prof = load_feedback_profile(name)
        res = try_profile(
            Path(args.walk), prof, out / prof.name, frames=args.frames, progress=not args.quiet
        )
        rows.append((prof.name, res.stats))
    print(f"{'':<22}" + "".join(f"{n:>16}" for n, _ in rows))
    for label, values in diff_rows([st for _, st in rows]):
        print(f"{label:<22}" + "".join(f"{v:>16.4g}" for v in values))
    print(f"outputs of each profile in {out}/<profile>/")
    return 0


def cmd_profile_new(args: argparse.Namespace) -> int:
    from app.profile_try import new_profile

    path = new_profile(args.name, args.from_preset, Path(args.out or f"{args.name}.yaml"))
    print(f"wrote {path}; edit it, then: assist profile try WALK --profile {path}")
    return 0


def cmd_studio(args: argparse.Namespace) -> int:
    from app.studio.serve import serve

    return serve(
        Path(args.walks),
        Path(args.profiles),
        Path(args.out),
        host=args.host,
        port=args.port,
        model=Path(args.model) if args.model else None,
    )


def register_profile(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    prof = sub.add_parser(
        "profile", help="fit a feedback profile: try it on a walk, compare two, start a new one"
    )
    psub = prof.add_subparsers(dest="profile_command", required=True, metavar="ACTION")
    p = psub.add_parser(
        "try", help="replay a walk with a profile: cues.jsonl, audio.wav, overlay.mp4, stats.json"
    )
    p.add_argument("walk", help="walk folder (or .mcap)")
    p.add_argument("--profile", default="default", help="preset name or YAML path [default]")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--model", help="ONNX model for the masks [the walk's labels, else the default model]"
    )
    p.add_argument("--frames", type=count_arg, help="only the first N frames")
    p.add_argument(
        "--play", action="store_true", help="then play audio.wav on the sound card (if any)"
    )
    quiet_argument(p)
    p.set_defaults(fn=cmd_profile_try)
    p = psub.add_parser("diff", help="compare two profiles on one walk")
    p.add_argument("a", help="first profile (preset or YAML)")
    p.add_argument("b", help="second profile (preset or YAML)")
    p.add_argument("walk", help="walk folder (or .mcap)")
    p.add_argument(
        "--out", default="assist-out/profile-diff", help="output folder [assist-out/profile-diff]"
    )
    p.add_argument("--frames", type=count_arg, help="only the first N frames")
    quiet_argument(p)
    p.set_defaults(fn=cmd_profile_diff)
    p = psub.add_parser("new", help="start a personal profile from a preset")
    p.add_argument("name", help="profile name")
    p.add_argument("--from", dest="from_preset", default="default", help="preset to copy [default]")
    p.add_argument("--out", help="YAML file to write [NAME.yaml]")
    p.set_defaults(fn=cmd_profile_new)


def register_studio(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "studio",
        help="a local web page to fit a profile: watch, listen, edit, compare A/B, save",
        description="Serve the studio on this machine only (127.0.0.1) and print its address. "
        "Walks are listed from --walks (and the bundled sample), profiles from --profiles, where "
        "saved profiles go; renders are written under --out. Needs: pip install -e '.[studio]'.",
    )
    p.add_argument("--walks", default="walks", help="folder of walk folders [walks]")
    p.add_argument(
        "--profiles", default="profiles", help="folder of the trainer's profiles [profiles]"
    )
    p.add_argument(
        "--out", default="assist-out/studio", help="where renders go [assist-out/studio]"
    )
    p.add_argument("--port", type=int, default=8765, help="port [8765; 0 picks a free one]")
    p.add_argument(
        "--host", default="127.0.0.1", help="address to listen on [127.0.0.1; another one warns]"
    )
    p.add_argument(
        "--model", help="ONNX model for the masks [each walk's labels, else the default model]"
    )
    p.set_defaults(fn=cmd_studio)

"""`daa dataset info|validate|show|gaze|merge|sample`: thin wrappers over daa.data."""

from __future__ import annotations

import argparse
import sys


def _info(args) -> int:
    from daa.data.reader import DaaDataset
    from daa.data.summary import format_summary

    with DaaDataset(args.path) as ds:
        print(format_summary(ds))
    return 0


def _validate(args) -> int:
    from daa.data.validate import validate_dataset

    notes: list[str] = []
    problems = validate_dataset(
        args.path, decode_video=not args.no_video, progress=sys.stderr.isatty(),
        deep=args.deep, notes=notes,
    )
    for p in problems:
        print(p)
    for note in notes:
        print(f"note: {note}")
    print(f"{args.path}: {'valid' if not problems else f'{len(problems)} problem(s)'}")
    return 1 if problems else 0


def _show(args) -> int:
    from daa.data.reader import DaaDataset
    from daa.data.show import render_episode

    with DaaDataset(args.path) as ds:
        out = render_episode(ds, args.episode, args.out, max_frames=args.frames)
    print(f"wrote {out}")
    return 0


def _gaze(args) -> int:
    from daa.data.gaze_stats import format_gaze_table, gaze_behaviour
    from daa.data.reader import DaaDataset

    with DaaDataset(args.path) as ds:
        episodes = None if args.episodes is None else list(range(min(args.episodes, ds.num_episodes)))
        print(format_gaze_table(gaze_behaviour(ds, episodes), ds.schema.fps))
    return 0


def _sample(args) -> int:
    from daa.data.schema import Schema
    from daa.data.synthetic import write_sample_dataset
    from daa.outdir import prepare_out_dir

    prepare_out_dir(args.path, "dataset sample")

    schema = Schema(image_height=args.height, image_width=args.width, image_kind=args.image_kind)
    write_sample_dataset(
        args.path, episodes=args.episodes, length=args.length, schema=schema, progress=True
    )
    print(f"wrote {args.path}")
    return 0


def _merge(args):
    from daa.data.merge import merge_datasets
    from daa.logs import Done
    from daa.outdir import prepare_out_dir

    prepare_out_dir(args.out, "--out")
    s = merge_datasets(args.sources, args.out, skip_existing=args.skip_existing,
                       progress=sys.stderr.isatty(), command=" ".join(["daa", *sys.argv[1:]]))
    skipped = f", {s.skipped} there before" if s.skipped else ""
    return Done(args.out, f"{s.episodes} episodes ({s.frames} frames) from {s.sources} datasets{skipped}")


def _at_least_one(text: str) -> int:
    """argparse type of a count that must be >= 1: a sample of 0 or -1 episodes would write
    nothing but a lock file and still report success."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text}")
    return value


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("dataset", help="inspect, check and render a dataset")
    sub = parser.add_subparsers(dest="dataset_command", metavar="ACTION", required=True)

    p = sub.add_parser("info", help="episodes, frames, hours, instructions, per-task-group table")
    p.add_argument("path")
    p.set_defaults(func=_info)

    p = sub.add_parser("validate", help="full integrity check; exit 1 listing every problem")
    p.add_argument("path")
    p.add_argument("--no-video", action="store_true", help="skip decoding every video frame")
    p.add_argument("--deep", action="store_true",
                   help="also verify every data and video file against the SHA-256 recorded "
                        "when it was written")
    p.set_defaults(func=_validate)

    p = sub.add_parser(
        "show", help="an episode as a PNG contact sheet or mp4, gaze and label drawn"
    )
    p.add_argument("path")
    p.add_argument("--episode", type=int, default=0, help="episode index (default 0)")
    p.add_argument("--out", required=True, help="output file, .png or .mp4")
    p.add_argument("--frames", type=int, default=24, help="frames in a contact sheet (default 24)")
    p.set_defaults(func=_show)

    p = sub.add_parser(
        "gaze", help="fixation lengths and how far the gaze leads the hand, per source and task group",
        description="How the recorded gaze behaves (daa.data.gaze_stats), e.g. a person's at "
        "daa teleop against the scripted expert's: daa dataset gaze data/human",
    )
    p.add_argument("path")
    p.add_argument("--episodes", type=_at_least_one, default=None,
                   help="only the first N episodes (default all)")
    p.set_defaults(func=_gaze)

    p = sub.add_parser(
        "merge", help="join datasets daa wrote (e.g. the shards of generate --ray) into one",
        description="Append every episode of the datasets named to --out (made, or an existing "
        "dataset), renumbered, videos copied, statistics and checksums recomputed. The datasets "
        "must agree on schema, calibration, video encoding and arm stiffness, and hold each "
        "scripted (task, seed) once (daa.data.merge).",
    )
    p.add_argument("sources", nargs="+", metavar="DATASET")
    p.add_argument("--out", required=True, help="the merged dataset")
    p.add_argument("--skip-existing", action="store_true",
                   help="skip episodes whose (task, seed) --out holds already (resumes an "
                        "interrupted merge) instead of refusing them")
    p.set_defaults(func=_merge)

    p = sub.add_parser("sample", help="write a synthetic sample dataset (moving shapes)")
    p.add_argument("path")
    p.add_argument("--episodes", type=_at_least_one, default=4, help="episodes (default 4)")
    p.add_argument("--length", type=_at_least_one, default=20, help="frames per episode (default 20)")
    p.add_argument("--height", type=int, default=90, help="image height (default 90)")
    p.add_argument("--width", type=int, default=160, help="image width (default 160)")
    p.add_argument("--image-kind", choices=("video", "image"), default="video",
                   help="mp4 video or PNG images (default video)")
    p.set_defaults(func=_sample)

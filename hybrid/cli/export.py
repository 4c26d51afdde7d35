"""`hybrid export REPORT.json --format csv|json-trajectory [--out FILE]`.

Writes the report's timed path as a joint trajectory (see :mod:`hybrid.export`).
Exit 2 when the report has no path, an untimed one, or is not a report.
"""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export", help="write a report's path as a joint trajectory (ROS JointTrajectory JSON or CSV)",
        description="Export the robot's joints of a planned path (hybrid plan --levels path --json) "
                    "with its time stamps, velocities and accelerations; the grasps and releases go "
                    "along (JSON: 'gripper', CSV: comment lines).",
        epilog="example:\n  hybrid export out/tower-6.json --format json-trajectory --out out/tower-6.traj.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("report", help="JSON report written by `hybrid plan --levels path --json`")
    p.add_argument("--format", choices=("json-trajectory", "csv"), default="json-trajectory")
    p.add_argument("--out", metavar="FILE", help="output file (default: standard output)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hybrid.errors import InputError
    from hybrid.export import FORMATS, trajectory_from_report
    from hybrid.io import atomic_write_text, check_outputs
    from hybrid.validation import load_report

    if args.out:
        check_outputs({"--out": args.out}, {"report": args.report})
    doc = load_report(args.report)
    tr = trajectory_from_report(doc, file=args.report)
    if tr is None:
        raise InputError("the report has no timed path: plan with --levels path (schema 2)",
                         file=args.report, field="path.t")
    text = FORMATS[args.format](tr, {"report": str(args.report), "plan": doc.get("plan", [])})
    if args.out:
        atomic_write_text(args.out, text)
    else:
        sys.stdout.write(text)
    return 0

"""`hybrid validate DOMAIN PROBLEM REPORT.json [--scene FILE]`: independent check.

Exit 0 when valid, 1 with the reasons when not, 2 on bad input.
"""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="check a plan report independently of the planner",
                       description="Validate the symbolic plan with unified-planning, the final "
                                   "configuration and the path with fcl and a stability test.")
    p.add_argument("domain")
    p.add_argument("problem")
    p.add_argument("report", help="JSON report written by `hybrid plan --json`")
    p.add_argument("--scene", metavar="FILE", help="scene file (defaults to the report's)")
    p.add_argument("--resolution", type=int, default=5,
                   help="path checks per time step (default 5)")
    p.add_argument("--json", metavar="OUT", help="write the validation result as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hybrid.io import atomic_write_json, check_writable
    from hybrid.validation import load_report, validate

    if args.json:
        check_writable(args.json, "--json")
    doc = load_report(args.report)
    scene = args.scene or (doc.get("inputs") or {}).get("scene")
    res = validate(args.domain, args.problem, doc, scene=scene, resolution=args.resolution)
    if args.json:
        atomic_write_json(args.json, res.to_json())
    if res.valid:
        print(f"valid: plan of {len(doc['plan'])} actions"
              + (", final configuration collision-free and stable" if scene else ""))
        return 0
    print("INVALID:")
    for r in res.reasons:
        print(f"  - {r}")
    return 1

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
    p.add_argument("--physics", action="store_true",
                   help="also simulate the final configuration with MuJoCo (pip install "
                        "hybrid[physics]); an object drifting >= 1 cm fails")
    p.add_argument("--physics-time", type=float, default=2.0, metavar="S",
                   help="simulated seconds for --physics (default 2)")
    p.add_argument("--physics-contacts", choices=("stiff", "soft"), default="stiff",
                   help="contact model for --physics: stiff (hard wood, default) or soft "
                        "(gives ~1 mm under load: a robustness test)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hybrid.io import atomic_write_json, check_outputs
    from hybrid.validation import load_report, validate

    if args.json:  # never over an input (`--json REPORT` replaced the report with the verdict)
        check_outputs({"--json": args.json}, {"domain": args.domain, "problem": args.problem,
                                              "report": args.report, "scene": args.scene})
    doc = load_report(args.report)
    scene = args.scene or (doc.get("inputs") or {}).get("scene")
    res = validate(args.domain, args.problem, doc, scene=scene, resolution=args.resolution)
    if args.physics:
        _physics(args, doc, scene, res)
    if args.json:
        atomic_write_json(args.json, res.to_json())
    if res.valid:
        path = res.checks.get("path") if isinstance(res.checks, dict) else None
        print(f"valid: plan of {len(doc['plan'])} actions"
              + (", final configuration collision-free and stable" if scene else "")
              + (f", path of {path['configurations']} configurations collision-free "
                 "(every robot link and object)"
                 if isinstance(path, dict) and "configurations" in path else ""))
        return 0
    print("INVALID:")
    for r in res.reasons:
        print(f"  - {r}")
    return 1


def _physics(args: argparse.Namespace, doc: dict, scene: str | None, res) -> None:
    """Simulate the report's final poses; add the drift table and any failure to ``res``."""
    from hybrid.errors import InputError
    from hybrid.physics import available, simulate
    from hybrid.world import load_scene

    if scene is None:
        raise InputError("--physics needs the scene (--scene FILE, or a report that names it)",
                         field="scene")
    if not available():
        raise InputError("--physics needs MuJoCo: pip install 'hybrid[physics]' (or mujoco)",
                         field="physics")
    if not doc.get("final_poses"):
        res.reasons.append("physics: the report has no final poses to simulate")
        res.valid = False
        return
    rep = simulate(load_scene(scene), doc["final_poses"], duration=args.physics_time,
                   contacts=args.physics_contacts)
    res.checks["physics"] = rep.to_json()
    res.reasons += rep.reasons()
    res.valid = not res.reasons
    print(f"physics: {len(rep.objects)} objects simulated for {rep.duration_s:g} s "
          f"({rep.contacts} contacts), "
          f"max drift {rep.max_drift_m * 1000:.2f} mm -> "
          + ("stands" if rep.stands else f"{len(rep.failed)} object(s) do not stand"))
    for n, o in sorted(rep.objects.items()):
        print(f"  {n:>12}  drift {o.drift_m * 1000:8.2f} mm  tilt {o.tilt_deg:6.2f} deg")

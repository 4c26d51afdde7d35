"""`hybrid bench physics`: do planned towers stand in a physics simulator?

On the paper's distribution of instances (``hybrid.world`` generator, 10 + rnd(20)
pieces; seeds 0..N-1, generated into a temporary directory), plan with MCTS and a
small rollout budget at ``--levels end`` (the final configuration is all that
matters here), then judge the final configuration twice: our own static-stability
check (:func:`hybrid.validation.check_configuration`: support, penetration, centre
of mass inside the support hull) and a MuJoCo simulation of ``--duration`` s
(:func:`hybrid.physics.simulate`: stands when no object drifts >= 1 cm). The last
row gives the fractions. Disagreements between the two columns are the point:
the static check is a model, the simulator an independent judge. ``pen_pairs``
counts object pairs that interpenetrate by more than 2 mm in the final
configuration (the simulator pushes those apart violently). ``physics_stands``
uses the default "stiff" contacts (hard wood); ``stands_soft`` repeats the
simulation with "soft" contacts that give ~1 mm under load, a robustness test
that a delicately balanced tower fails.
"""

from __future__ import annotations

import argparse

DESCRIPTION = "fraction of planned towers that stand in MuJoCo vs. the static-stability check"
COLUMNS = ["instance", "objects", "placed", "score", "feasible", "static_check", "pen_pairs",
           "physics_stands", "max_drift_m", "worst", "stands_soft", "plan_s", "sim_s"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--instances", type=int, default=10, metavar="N",
                   help="instances (seeds 0..N-1; default 10)")
    p.add_argument("--first-seed", type=int, default=0, metavar="S", help="first seed (default 0)")
    p.add_argument("--rollouts", type=int, default=30, help="MCTS rollouts per instance (default 30)")
    p.add_argument("--duration", type=float, default=2.0, metavar="S",
                   help="simulated seconds (default 2)")
    p.add_argument("--objects", type=int, default=None, metavar="N",
                   help="fixed piece count (default: the paper's 10 + rnd(20))")


def run(args: argparse.Namespace) -> list[dict]:
    import tempfile
    import time
    from pathlib import Path

    import hybrid
    from hybrid.errors import InputError
    from hybrid.physics import available, simulate
    from hybrid.validation import check_configuration
    from hybrid.world.tower import generate_tower

    if args.instances < 1 or args.rollouts < 1:
        raise InputError("--instances and --rollouts must be >= 1", field="--instances")
    if not available():
        raise InputError("bench physics needs MuJoCo: pip install 'hybrid[physics]'", field="physics")
    domain = Path(__file__).resolve().parents[2] / "pddl" / "tower" / "domain.pddl"
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="hybrid-bench-physics-") as tmp:
        for seed in range(args.first_seed, args.first_seed + args.instances):
            inst = generate_tower(args.objects, seed)
            prob, scene_path = Path(tmp) / f"{inst.name}.pddl", Path(tmp) / f"{inst.name}.yaml"
            prob.write_text(inst.pddl)
            scene_path.write_text(inst.scene)
            problem = hybrid.load(domain, prob, scene=scene_path)
            t0 = time.perf_counter()
            sol = hybrid.plan(problem, search="mcts", search_options=[f"rollouts={args.rollouts}"],
                              seed=seed, levels="end")
            plan_s = time.perf_counter() - t0
            doc = sol.to_json()
            row = {"instance": inst.name, "objects": len(inst.pieces),
                   "placed": sum(a.startswith("(place") for a in doc["plan"]),
                   "score": doc["objective"], "feasible": doc["feasible"], "plan_s": plan_s}
            final = doc["final_poses"]
            if final:
                reasons, info = check_configuration(problem.scene, final)
                t1 = time.perf_counter()
                rep = simulate(problem.scene, final, duration=args.duration)
                row.update(static_check=not reasons, pen_pairs=info.get("penetrating_pairs"),
                           physics_stands=rep.stands,
                           max_drift_m=rep.max_drift_m,
                           worst=max(rep.objects, key=lambda n: rep.objects[n].drift_m, default=None),
                           sim_s=time.perf_counter() - t1)
                row["stands_soft"] = simulate(problem.scene, final, duration=args.duration,
                                              contacts="soft").stands
            rows.append(row)
    judged = [r for r in rows if "physics_stands" in r]
    n = max(1, len(judged))
    rows.append({"instance": f"fraction of {len(judged)}",
                 "feasible": sum(bool(r["feasible"]) for r in rows) / max(1, len(rows)),
                 "static_check": sum(r["static_check"] for r in judged) / n,
                 "physics_stands": sum(r["physics_stands"] for r in judged) / n,
                 "stands_soft": sum(r["stands_soft"] for r in judged) / n,
                 "max_drift_m": max((r["max_drift_m"] for r in judged), default=None)})
    return rows

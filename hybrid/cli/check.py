"""`hybrid check DOMAIN PROBLEM [--scene FILE]`: parse, ground, summarize.

The first command a user runs on their own files: it proves the PDDL reads,
shows what the grounder made of it (objects per type, ground actions per
schema) and the kinematic structure the movable/support extension gives the
initial state, so a wrong declaration is visible before any planning.
"""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check", help="parse and ground a PDDL problem, print a summary")
    p.add_argument("domain", metavar="DOMAIN", help="PDDL domain file")
    p.add_argument("problem", metavar="PROBLEM", help="PDDL problem file")
    p.add_argument("--scene", metavar="FILE", help="also load a scene file against the problem")
    p.add_argument("--max-objects", type=int, metavar="N",
                   help="refuse problems with more objects, before parsing (default 1000, "
                        "or $HYBRID_MAX_OBJECTS)")
    p.set_defaults(func=run)


def _support_tree(ks) -> list[str]:
    """The support forest as indented lines; an object with several supporters is
    listed under each, marked with its other supporters."""
    lines: list[str] = []
    children = ks.children
    placed = set(ks.supports)

    def walk(x: str, depth: int, seen: frozenset[str]) -> None:
        kids = children.get(x, ())
        leaves = [y for y in kids if y not in children and len(ks.supports[y]) == 1]
        if len(leaves) > 6:  # many pieces on one table: one line, not a screenful
            tag = lambda y: y + ("*" if y in ks.movable else "")
            lines.append("  " * depth + f"- {len(leaves)} objects: " + " ".join(map(tag, leaves))
                         + ("  (* movable)" if any(y in ks.movable for y in leaves) else ""))
            kids = tuple(y for y in kids if y not in leaves)
        for y in kids:
            others = [s for s in ks.supports[y] if s != x]
            tags = []
            if others:
                tags.append("also on " + ", ".join(others))
            if y in ks.movable:
                tags.append("movable")
            lines.append("  " * depth + f"- {y}" + (f"  [{'; '.join(tags)}]" if tags else ""))
            if y not in seen:
                walk(y, depth + 1, seen | {y})

    roots = [o for o in ks.objects if o not in placed and (o in children or o in ks.fixed)]
    for r in roots:
        tag = " (fixed)" if r in ks.fixed else ""
        lines.append(f"  {r}{tag}")
        walk(r, 2, frozenset({r}))
    if ks.held:
        lines.append(f"  held: {ks.held}")
    loose = [o for o in ks.objects if o not in placed and o not in children and o not in ks.fixed
             and o != ks.held]
    if loose and (ks.supports or ks.fixed):
        lines.append("  resting on nothing: " + ", ".join(loose))
    return lines


def run(args: argparse.Namespace) -> int:
    from hybrid.io import check_problem_size
    from hybrid.symbolic import load_task

    check_problem_size(args.problem, args.max_objects)
    task = load_task(args.domain, args.problem)
    out: list[str] = [f"domain  {args.domain}", f"problem {args.problem}", ""]

    out.append("types (type <- parent):")
    for t, parent in sorted(task.types.items()):
        out.append(f"  {t}" + (f" <- {parent}" if parent else ""))
    by_type: dict[str, list[str]] = {}
    for o, t in task.objects.items():
        by_type.setdefault(t, []).append(o)
    out.append(f"objects: {len(task.objects)}")
    for t, objs in sorted(by_type.items()):
        out.append(f"  {t} ({len(objs)}): {' '.join(objs)}")

    counts = task.schema_counts()
    out.append(f"ground actions: {task.num_actions}")
    w = max((len(n) for n in counts), default=0)
    for name, k in counts.items():
        out.append(f"  {name.ljust(w)}  {k}")
    g = task.grounding
    n_static = sum(g.static)
    out.append(f"fluent atoms: {task.num_atoms} (static predicates pruned: "
               f"{', '.join(p for p, s in zip(g.preds, g.static) if s) or 'none'})")
    out.append(f"initially applicable: {len(task.applicable(task.init))}")
    goal = "none (no symbolic goal)" if not task.has_goal else (
        "satisfied initially" if task.is_goal(task.init) else "not satisfied initially")
    out.append(f"goal: {goal}")
    if g.has_costs:
        c = g.cost
        out.append(f"action costs: from :action-costs (total-cost): min {c.min():g}, "
                   f"max {c.max():g}" if len(c) else "action costs: from :action-costs")
    else:
        out.append("action costs: unit")
    out.append("features: " + (", ".join(task.features) or "typed STRIPS"))
    if task.warnings:
        out.append(f"warnings: {len(task.warnings)} (printed above)")
    del n_static

    ext = task.extension
    if ext.declared:
        out.append("extension: support " + (", ".join(ext.support) or "-")
                   + "; grasp " + (", ".join(ext.grasp) or "-")
                   + "; movable " + (", ".join(ext.movable) or "-")
                   + "; fixed types " + (", ".join(ext.fixed_types) or "-"))
        ks = task.kinematics(task.init)
        out.append("initial kinematic structure:")
        out.extend(_support_tree(ks))
        out.append("  movable: " + (", ".join(sorted(ks.movable)) or "none"))
    else:
        out.append("extension: none declared (classical PDDL: empty kinematic structure)")
    out.append(f"parse time:  {task.parse_time_s:.3f} s")
    out.append(f"ground time: {task.ground_time_s:.3f} s")

    if args.scene:
        try:
            from hybrid.world import load_scene  # type: ignore[attr-defined]
        except ImportError:
            out.append(f"scene {args.scene}: scene check not available yet "
                       "(hybrid.world.load_scene is not installed)")
        else:
            scene = load_scene(args.scene, task=task)
            out.append(f"scene {args.scene}: OK" + (f" ({scene})" if _short(scene) else ""))
    print("\n".join(out))
    return 0


def _short(obj: object) -> bool:
    return len(repr(obj)) <= 100

"""hybrid: Logic-Geometric Programming for task and motion planning.

Symbolic search over PDDL action sequences, informed by optimization of the
final geometric configuration (the effective end space), then keyframes and a
full path across kinematic switches (Toussaint, IJCAI 2015).
"""

__version__ = "0.1.0"

__all__ = ["load", "plan", "validate", "Problem", "Solution"]


def __getattr__(name: str):
    # Lazy: `import hybrid` stays cheap (the CLI imports what each command needs).
    if name in ("load", "plan", "Problem"):
        from hybrid import api

        return getattr(api, name)
    if name == "validate":
        from hybrid.validation import validate

        return validate
    if name == "Solution":
        from hybrid.report import Solution

        return Solution
    raise AttributeError(f"module 'hybrid' has no attribute '{name}'")

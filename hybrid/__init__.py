"""hybrid: Logic-Geometric Programming for task and motion planning.

Symbolic search over PDDL action sequences, informed by optimization of the
final geometric configuration (the effective end space), then keyframes and a
full path across kinematic switches (Toussaint, IJCAI 2015).
"""

__version__ = "0.1.0"

"""Levels 2 and 3 of the method (paper section 4.2): keyframes and full paths for a
symbolic skeleton, built from :mod:`hybrid.komo` problems and solvers.

- :mod:`hybrid.motion.manip`: pick-and-place sequences across kinematic switches as
  KOMO problems (the manipulation schedule, grasp and place equalities);
- :mod:`hybrid.motion.skeleton`: the bridge from a skeleton's kinematic switches to
  those problems; level 2 (keyframes) and level 3 (the path);
- :mod:`hybrid.motion.phases`: level 3 per phase between fixed keyframes, each phase
  started from a collision-free initial path and retried alone when it fails.

This package imports :mod:`hybrid.komo` and :mod:`hybrid.world`; neither imports it.
"""

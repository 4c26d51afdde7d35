# pddl/shelf/into-cup.pddl: a fixed open cup (outer radius 8 cm, 10 cm tall, 8 mm wall
# and floor) on a table; the post k1 (radius 2.5 cm, 16 cm tall, so the hand stays above
# the rim) goes in and rests on the cup's floor. The cup is collided as its floor disc and
# 12 convex wall segments, in levels 1-3 and in `hybrid validate`.
robot: default
objects:
  table: {shape: box, size: [0.6, 0.8, 0.04], position: [0.7, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  cup: {shape: cup, size: [0.08, 0.1], wall: 0.008, position: [0.75, 0.15, 0.65], fixed: true, color: [0.9, 0.9, 1.0]}
  k1: {shape: cylinder, size: [0.025, 0.16], position: [0.6, -0.2, 0.68], color: [0.9, 0.2, 0.2]}

; k1 stands under a low shelf board (an obstacle: in the scene, not in the problem) with
; 4 cm of room above it: no hand gets in from above, a side grasp slides it out.
; Scene: geometry/shelf-obstacle.yaml.
(define (problem shelf-obstacle)
  (:domain shelf)
  (:objects table tray - surface
            k1 k2 - box)
  (:init (handempty) (on k1 table) (on k2 table))
  (:goal (and (on k1 tray) (on k2 tray)))
)

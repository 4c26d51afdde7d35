; A post goes into an open cup standing on the table: it rests on the cup's inner floor,
; inside its wall (the cup is a floor disc and a ring of convex wall segments).
; Scene: geometry/into-cup.yaml.
(define (problem into-cup)
  (:domain shelf)
  (:objects table cup - surface
            k1 - box)
  (:init (handempty) (on k1 table))
  (:goal (on k1 cup))
)

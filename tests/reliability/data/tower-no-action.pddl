; Tower domain, no action applicable: the hand is not empty (and holds nothing),
; so nothing can be picked, and the goal (handempty) is never reached.
(define (problem tower-no-action)
  (:domain tower)
  (:objects side target - table
            c1 c2 - cylinder
            b1 - board)
  (:init (build-on target)
         (on c1 side) (on c2 side) (on b1 side)
         (lt c1 c2))
  (:goal (handempty))
)

; Tower domain with only boards: a board goes on posts only, so nothing can be
; stacked (every pick is a dead end); the only plan that ends with an empty
; hand is the empty one, which builds nothing.
(define (problem tower-boards-only)
  (:domain tower)
  (:objects side target - table
            b1 b2 b3 - board)
  (:init (handempty)
         (build-on target)
         (on b1 side) (on b2 side) (on b3 side))
  (:goal (handempty))
)

; An unreachable goal: b1 on b2 and b2 on b1 at once (the reachable space is finite).
(define (problem bw-unreachable)
  (:domain blocksworld)
  (:objects table - surface
            b1 b2 b3 - block)
  (:init (handempty)
         (on b1 table) (on b2 table) (on b3 b1)
         (clear b2) (clear b3))
  (:goal (and (on b1 b2) (on b2 b1)))
)

; No action is applicable: the hand is not empty but holds nothing.
(define (problem bw-no-action)
  (:domain blocksworld)
  (:objects table - surface
            b1 b2 - block)
  (:init (on b1 table) (on b2 table) (clear b1) (clear b2))
  (:goal (and (on b1 b2)))
)

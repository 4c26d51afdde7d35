; Reverse a tower of four blocks.
(define (problem blocks-4)
  (:domain blocksworld)
  (:objects table - surface
            b1 b2 b3 b4 - block)
  (:init (handempty)
         (on b1 table) (on b2 b1) (on b3 b2) (on b4 b3)
         (clear b4))
  (:goal (and (on b4 table) (on b3 b4) (on b2 b3) (on b1 b2)))
)

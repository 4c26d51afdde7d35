; Two towers of three into one tower of six, interleaved.
(define (problem blocks-6)
  (:domain blocksworld)
  (:objects table - surface
            b1 b2 b3 b4 b5 b6 - block)
  (:init (handempty)
         (on b1 table) (on b2 b1) (on b3 b2)
         (on b4 table) (on b5 b4) (on b6 b5)
         (clear b3) (clear b6))
  (:goal (and (on b1 b4) (on b4 b2) (on b2 b5) (on b5 b3) (on b3 b6)))
)

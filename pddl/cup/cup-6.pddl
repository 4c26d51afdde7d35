; A cup, two cylinders, a block and two boards.
(define (problem cup-6)
  (:domain cup)
  (:objects table - surface
            c1 c2 - cylinder
            k1 - block
            b1 b2 - board
            cup - container)
  (:init (handempty)
         (on c1 table) (on c2 table) (on k1 table)
         (on b1 table) (on b2 table) (on cup table)
         (lt c1 c2) (lt c1 k1) (lt c2 k1))
  (:goal (handempty))
)

# A tall man walks in while capture learns its background (his walk is not seen), sits on a low
# armchair, stays, gets up and stands: his stature is never learnt (tests/tracker/test_top.py).
description: A 1.82 m man sits down on a 0.40 m armchair as the background is learnt, stays 14 s, gets up and stands still.
duration_s: 26
fps: 15
room:
  size: [5.5, 4.2, 2.6]
  floor: {texture: tiles, colour: [160, 150, 140]}
  walls: [190, 200, 210]
  furniture:
    - {id: armchair, kind: sofa, min: [2.7, 2.9, 0], max: [3.5, 3.7, 0.40], back: north, colour: [90, 60, 40]}
    - {id: table, kind: table, min: [0.5, 0.5, 0], max: [1.5, 1.2, 0.74]}
lighting:
  ambient: 0.8
people:
  - id: max
    height: 1.82
    build: 1.1
    shirt: blue
    trousers: grey
    hair: hair-grey
    start: {at: [3.1, 1.4], heading: 90}
    actions:
      - walk: {to: [3.1, 2.7], speed: 0.8}
      - sit: {on: armchair, duration: 14}
      - stand_up: 1.5
      - stand: 8
expect: {fall_alarm: false, people: 1}

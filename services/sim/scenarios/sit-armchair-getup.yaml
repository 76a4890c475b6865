# A seated person gets up after the background has been updated around them (issue 6): with the
# paper's beta = 4 min this takes minutes, so the test runs it with beta_s = 15 s.
description: Someone sits still in an armchair in the middle of the room for 40 s, gets up, walks away and stands (no alarm; the legs must leave no ghost on the floor).
duration_s: 75
fps: 15
room:
  size: [6.0, 4.0, 2.7]
  floor: {texture: planks, colour: [150, 110, 75]}
  walls: [215, 210, 195]
  furniture:
    - {id: armchair, kind: chair, min: [3.2, 1.9, 0], max: [3.8, 2.5, 0.45], back: east, colour: [90, 70, 120]}
    - {id: table, kind: table, min: [1.0, 0.5, 0], max: [2.2, 1.3, 0.74]}
  doors:
    - {id: hall, wall: south, at: 5.0}
people:
  - id: sam
    height: 1.74
    shirt: blue
    trousers: black
    hair: hair-grey
    start: {at: [1.5, 2.5], heading: 0}
    actions:
      - walk: {to: [2.7, 2.2], speed: 0.9}
      - sit: {on: armchair, duration: 40}
      - stand_up: 1.5
      - walk: {to: [1.5, 3.0], speed: 0.9}
      - stand: 20
expect: {fall_alarm: false, people: 1}

# A tall man lies down on a high sofa (issue 24): the top of his hull sits at the lying probe's limit.
description: A 1.86 m man lies down on a 0.52 m high sofa for 40 s and gets up (must not alarm; one track on him).
duration_s: 60
fps: 15
room:
  size: [5.5, 4.2, 2.6]
  floor: {texture: tiles, colour: [160, 150, 135]}
  walls: [205, 210, 200]
  furniture:
    - {id: sofa, kind: sofa, min: [0.5, 3.25, 0], max: [2.6, 4.15, 0.52], back: north, colour: [70, 90, 60]}
    - {id: table, kind: table, min: [3.4, 0.4, 0], max: [4.6, 1.2, 0.74]}
    - {id: wardrobe, kind: wardrobe, min: [4.9, 2.0, 0], max: [5.45, 3.2, 2.0]}
  doors:
    - {id: hall, wall: south, at: 2.0}
lighting:
  ambient: 0.85
people:
  - id: ivan
    height: 1.86
    shirt: blue
    trousers: black
    hair: hair-grey
    start: {at: [3.6, 2.2], heading: 180}
    actions:
      - walk: {to: [1.5, 2.7], speed: 0.8}
      - lie_down: {on: sofa, duration: 40}
      - stand_up: 2
      - walk: {to: [3.0, 2.0], speed: 0.8}
expect: {fall_alarm: false, people: 1}

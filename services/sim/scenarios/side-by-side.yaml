# Paper section IV: two people close together may be one race; they must be two again once they part.
description: Two people walk in side by side (35 cm apart) across the room for 4 s, stop and talk for 3 s, then part (one north-west, one south-east).
duration_s: 16
fps: 15
room:
  size: [6.0, 4.0, 2.7]
  floor: {texture: planks, colour: [150, 110, 75]}
  walls: [215, 210, 195]
  furniture:
    - {id: table, kind: table, min: [2.6, 0.3, 0], max: [3.8, 0.9, 0.74]}
  doors:
    - {id: hall, wall: south, at: 5.0}
people:
  - id: anna
    height: 1.66
    shirt: red
    trousers: navy
    start: {at: [0.9, 2.15], heading: 0}
    actions:
      - walk: {to: [3.6, 2.15], speed: 0.8}
      - stand: 3
      - walk: {to: [1.5, 3.3], speed: 0.9}
      - stand: 3
  - id: bob
    height: 1.80
    build: 1.1
    shirt: yellow
    trousers: black
    hair: hair-blond
    start: {at: [0.9, 1.8], heading: 0}
    actions:
      - walk: {to: [3.6, 1.8], speed: 0.8}
      - stand: 3
      - walk: {to: [4.8, 0.9], speed: 0.9}
      - stand: 3
expect: {fall_alarm: false, people: 2}

# Light that drifts slowly (issue 24), a seated person: a dimmer room, a slower drift, other furniture and clothes.
description: A tall man sits still on the sofa for 50 s while the light drifts +-12 % (60 s period); no alarm.
duration_s: 65
fps: 15
room:
  size: [5.0, 4.5, 2.6]
  floor: {texture: tiles, colour: [170, 165, 150]}
  walls: [200, 205, 215]
  furniture:
    - {id: sofa, kind: sofa, min: [1.2, 3.6, 0], max: [3.2, 4.45, 0.45], back: north, colour: [60, 80, 110]}
    - {id: table, kind: table, min: [3.6, 0.4, 0], max: [4.6, 1.2, 0.74]}
    - {id: wardrobe, kind: wardrobe, min: [0.05, 0.4, 0], max: [0.6, 1.6, 2.0]}
  doors:
    - {id: hall, wall: south, at: 2.5}
lighting:
  ambient: 0.7
  drift: 0.12
  drift_period_s: 60
people:
  - id: tom
    height: 1.86
    shirt: green
    trousers: blue
    hair: hair-grey
    start: {at: [2.2, 1.5], heading: 90}
    actions:
      - walk: {to: [2.2, 3.0], speed: 0.9}
      - sit: {on: sofa, duration: 52}
expect: {fall_alarm: false, people: 1}

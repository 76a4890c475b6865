# Light that drifts slowly (issue 24), two still people: one standing, one seated on a chair, a bright
# room whose light drifts +-14 % over 90 s.
description: Two people stay still for 45 s, one standing by the east wall, one seated on a chair, while the light drifts +-14 % (90 s period); no alarm.
duration_s: 60
fps: 15
room:
  size: [6.0, 4.0, 2.7]
  floor: {texture: planks, colour: [120, 90, 60]}
  walls: [225, 220, 205]
  furniture:
    - {id: chair, kind: chair, min: [1.2, 1.0, 0], max: [1.7, 1.5, 0.45], back: south, colour: [140, 100, 60]}
    - {id: table, kind: table, min: [2.6, 0.5, 0], max: [3.8, 1.3, 0.74]}
  doors:
    - {id: hall, wall: south, at: 5.0}
lighting:
  ambient: 1.0
  drift: 0.14
  drift_period_s: 90
people:
  - id: rosa
    height: 1.58
    shirt: red
    trousers: black
    hair: hair-grey
    start: {at: [2.0, 3.0], heading: 0}
    actions:
      - walk: {to: [4.4, 2.8], speed: 0.8}
      - stand: 52
  - id: luis
    height: 1.75
    shirt: white
    trousers: blue
    start: {at: [2.5, 2.2], heading: 180}
    actions:
      - walk: {to: [1.8, 1.6], speed: 0.8}
      - sit: {on: chair, duration: 50}
expect: {fall_alarm: false, people: 2}

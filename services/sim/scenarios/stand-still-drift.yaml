# Light that drifts slowly (issue 24): clouds, a lamp warming up. A still person must stay tracked at their
# height while the whole image brightens and darkens by 12 % (a bright room: its white walls swing by more
# than capture's motion threshold).
description: In a bright room someone walks to the table and stands still there for 45 s while the light drifts +-12 % (40 s period); no alarm.
duration_s: 60
fps: 15
room:
  size: [6.0, 4.0, 2.7]
  floor: {texture: planks, colour: [150, 110, 75]}
  walls: [240, 235, 225]
  furniture:
    - {id: sofa, kind: sofa, min: [0.4, 3.05, 0], max: [2.4, 3.95, 0.45], back: north, colour: [120, 60, 50]}
    - {id: table, kind: table, min: [2.6, 0.5, 0], max: [3.8, 1.3, 0.74]}
  doors:
    - {id: hall, wall: south, at: 5.0}
lighting:
  ambient: 1.0
  drift: 0.12
  drift_period_s: 40
people:
  - id: anna
    height: 1.66
    shirt: purple
    trousers: beige
    start: {at: [1.0, 2.0], heading: 0}
    actions:
      - walk: {to: [3.2, 1.8], speed: 1.0}
      - stand: 50
expect: {fall_alarm: false, people: 1}

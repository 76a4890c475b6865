description: Someone walks to the sofa and sits still on it for five minutes, then gets up (no alarm; the track must survive the stillness).
duration_s: 315
fps: 15
room:
  size: [6.0, 4.0, 2.7]
  floor: {texture: planks, colour: [150, 110, 75]}
  walls: [215, 210, 195]
  furniture:
    - {id: sofa, kind: sofa, min: [0.4, 3.05, 0], max: [2.4, 3.95, 0.45], back: north, colour: [120, 60, 50]}
    - {id: table, kind: table, min: [2.6, 0.5, 0], max: [3.8, 1.3, 0.74]}
    - {id: wardrobe, kind: wardrobe, min: [0.05, 1.3, 0], max: [0.6, 2.4, 2.0]}
  doors:
    - {id: hall, wall: south, at: 5.0}
people:
  - id: bob
    height: 1.75
    build: 1.1
    shirt: green
    trousers: grey
    hair: hair-grey
    start: {at: [3.0, 2.0], heading: 180}
    actions:
      - walk: {to: [1.4, 2.5], speed: 0.9}
      - sit: {on: sofa, duration: 300}
      - stand_up: 1.5
      - walk: {to: [3.0, 1.8], speed: 0.9}
expect: {fall_alarm: false, people: 1}

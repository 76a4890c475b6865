description: A person lies down on the bed for 80 s and gets up again (must not alarm).
duration_s: 100
fps: 15
room:
  size: [5.0, 4.0, 2.6]
  floor: {texture: carpet, colour: [140, 130, 120]}
  walls: [200, 210, 220]
  furniture:
    - {id: bed, kind: bed, min: [0.3, 2.0, 0], max: [2.4, 3.9, 0.5], colour: [210, 200, 220]}
    - {id: wardrobe, kind: wardrobe, min: [4.4, 1.2, 0], max: [4.95, 2.2, 2.0]}
    - {id: chair, kind: chair, min: [3.0, 0.2, 0], max: [3.5, 0.7, 0.45], back: south}
  doors:
    - {id: hall, wall: south, at: 4.2}
people:
  - id: anna
    height: 1.65
    shirt: teal
    trousers: grey
    start: {at: [3.5, 1.5], heading: 180}
    actions:
      - walk: {to: [2.7, 2.8], speed: 0.8}
      - lie_down: {on: bed, duration: 80}
      - stand_up: 2
      - walk: {to: [3.5, 1.4], speed: 0.8}
expect: {fall_alarm: false, people: 1}

description: A person crouches to pick something up, walks on, then bends down to pick up a second thing (must not alarm).
duration_s: 25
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
  - id: anna
    height: 1.68
    shirt: purple
    trousers: beige
    start: {at: [1.0, 1.5], heading: 0}
    actions:
      - walk: {to: [2.5, 2.0], speed: 1.0}
      - crouch: {style: crouch, hold: 3.0}
      - walk: {to: [4.3, 2.0], speed: 1.0}
      - crouch: {style: bend, hold: 2.0}
      - walk: {to: [3.0, 2.4], speed: 1.0}
      - stand: 3
expect: {fall_alarm: false, people: 1}

description: One person walks a loop around the living room and stops in the middle.
duration_s: 30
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
    shirt: red
    trousers: navy
    hair: hair-black
    start: {at: [1.0, 1.0], heading: 0}
    actions:
      - walk: {to: [4.6, 1.8], speed: 1.1}
      - walk: {to: [4.5, 2.8], speed: 1.1}
      - walk: {to: [1.5, 2.5], speed: 1.0}
      - walk: {to: [3.0, 2.0], speed: 0.8}
      - stand: 5
expect: {fall_alarm: false, people: 1}

description: Two people walk from opposite corners and cross paths in the middle of the room.
duration_s: 20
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
    height: 1.65
    shirt: red
    trousers: navy
    start: {at: [0.8, 0.8], heading: 30}
    actions:
      - walk: {to: [4.8, 2.6], speed: 1.0}
      - stand: 2
      - walk: {to: [1.0, 2.4], speed: 1.0}
  - id: bob
    height: 1.80
    build: 1.1
    shirt: yellow
    trousers: black
    hair: hair-blond
    start: {at: [4.8, 0.8], heading: 150}
    actions:
      - walk: {to: [0.9, 2.6], speed: 1.1}
      - stand: 2
      - walk: {to: [4.5, 1.9], speed: 1.0}
expect: {fall_alarm: false, people: 2}

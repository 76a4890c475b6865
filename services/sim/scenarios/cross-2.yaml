description: Two people walk in from the west and east walls for two seconds, then cross paths in the middle of the room (t ~ 4 s), stand, and cross again on the way back (t ~ 11 s).
duration_s: 22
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
    start: {at: [0.7, 2.2], heading: -60}
    actions:
      - walk: {to: [1.2, 1.2], speed: 0.55}
      - walk: {to: [4.8, 2.6], speed: 1.0}
      - stand: 2
      - walk: {to: [1.0, 2.4], speed: 1.0}
  - id: bob
    height: 1.80
    build: 1.1
    shirt: yellow
    trousers: black
    hair: hair-blond
    start: {at: [5.2, 2.2], heading: -130}
    actions:
      - walk: {to: [4.4, 1.2], speed: 0.65}
      - walk: {to: [0.9, 2.6], speed: 1.1}
      - stand: 2
      - walk: {to: [4.5, 1.9], speed: 1.0}
expect: {fall_alarm: false, people: 2}

description: Two people cross in the middle while a third enters through the door and joins them.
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
    height: 1.65
    shirt: red
    trousers: navy
    start: {at: [0.8, 0.8], heading: 30}
    actions:
      - walk: {to: [4.6, 2.6], speed: 1.0}
      - walk: {to: [1.2, 2.4], speed: 1.0}
  - id: bob
    height: 1.80
    build: 1.1
    shirt: yellow
    trousers: black
    hair: hair-blond
    start: {at: [4.6, 0.9], heading: 150}
    actions:
      - walk: {to: [0.9, 2.6], speed: 1.1}
      - walk: {to: [4.0, 1.8], speed: 1.0}
  - id: carla
    height: 1.58
    build: 0.9
    shirt: cyan
    trousers: maroon
    skin: skin-dark
    hair: hair-black
    actions:
      - wait: 3
      - enter: {door: hall, speed: 0.9}
      - walk: {to: [3.0, 2.2], speed: 0.9}
      - walk: {to: [2.0, 1.6], speed: 0.9}
      - stand: 5
expect: {fall_alarm: false, people: 3}

description: A person walks into the room centre, stands, falls sideways at t = 6 s and stays on the floor for 75 s (fall alarm).
duration_s: 85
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
    hair: hair-grey
    start: {at: [4.5, 2.0], heading: 180}
    actions:
      - walk: {to: [3.0, 2.2], speed: 0.9}
      - turn: {heading: 90}
      - wait: {until: 6.0}
      - fall: {direction: sideways, duration: 0.9}
      - lie: 80
expect: {fall_alarm: true, people: 1}

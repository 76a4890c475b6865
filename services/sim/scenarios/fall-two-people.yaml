description: Two people walk about; at t = 8 s one of them (anna) falls forward and stays down while the other (bob) keeps walking (one fall alarm, on anna's track).
duration_s: 40
fps: 15
room:
  size: [6.0, 4.0, 2.7]
  floor: {texture: planks, colour: [150, 110, 75]}
  walls: [215, 210, 195]
  furniture:
    - {id: sofa, kind: sofa, min: [0.4, 3.05, 0], max: [2.4, 3.95, 0.45], back: north, colour: [120, 60, 50]}
    - {id: table, kind: table, min: [2.6, 0.5, 0], max: [3.8, 1.3, 0.74]}
  doors:
    - {id: hall, wall: south, at: 5.0}
people:
  - id: anna
    height: 1.66
    shirt: red
    trousers: navy
    hair: hair-grey
    start: {at: [1.0, 1.0], heading: 20}
    actions:
      - walk: {to: [2.2, 1.9], speed: 0.8}
      - walk: {to: [2.0, 1.5], speed: 0.7}
      - wait: {until: 8.0}
      - fall: {direction: sideways, duration: 1.0}
      - lie: 40
  - id: bob
    height: 1.80
    shirt: yellow
    trousers: black
    hair: hair-blond
    start: {at: [5.2, 1.2], heading: 120}
    actions:
      - walk: {to: [4.6, 3.0], speed: 0.8}
      - walk: {to: [5.2, 1.8], speed: 0.8}
      - walk: {to: [4.4, 2.6], speed: 0.8}
      - walk: {to: [5.3, 3.2], speed: 0.8}
      - walk: {to: [4.5, 1.4], speed: 0.8}
      - walk: {to: [5.2, 2.8], speed: 0.8}
      - walk: {to: [4.6, 1.6], speed: 0.8}
expect: {fall_alarm: true, people: 2, notes: "exactly one fall alarm, on anna"}

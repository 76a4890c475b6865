description: A person falls forward at t~6 s, stays down 20 s and gets up (a pending fall alarm must be cancelled).
duration_s: 45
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
    start: {at: [4.5, 2.0], heading: 180}
    actions:
      - walk: {to: [3.0, 2.0], speed: 0.9}
      - wait: {until: 6.0}
      - fall: {direction: forward, duration: 0.8}
      - lie: 20
      - get_up: 3.5
      - stand: 2
      - walk: {to: [3.5, 2.2], speed: 0.7}
expect: {fall_alarm: false, alarm_cancelled: true, people: 1}

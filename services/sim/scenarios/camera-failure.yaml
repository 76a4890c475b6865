description: A person walks while cam2 fails from 8 s to 16 s (no frames; the capture watchdog must notice and recover).
duration_s: 24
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
cameras:
  - {id: cam1, position: [0.1, 0.1, 2.4], look_at: [3.0, 2.0, 0.8]}
  - {id: cam2, position: [5.9, 0.1, 2.4], look_at: [3.0, 2.0, 0.8], failures: [{start: 8.0, end: 16.0}]}
  - {id: cam3, position: [5.9, 3.9, 2.4], look_at: [3.0, 2.0, 0.8]}
  - {id: cam4, position: [0.1, 3.9, 2.4], look_at: [3.0, 2.0, 0.8]}
people:
  - id: anna
    height: 1.68
    shirt: red
    trousers: navy
    start: {at: [1.0, 1.0], heading: 0}
    actions:
      - walk: {to: [4.6, 1.8], speed: 0.8}
      - walk: {to: [4.5, 2.8], speed: 0.8}
      - walk: {to: [1.5, 2.5], speed: 0.8}
      - stand: 5
expect: {fall_alarm: false, people: 1}

description: At night the room light is dim; cam1 and cam3 are greyscale infrared cameras, cam2 and cam4 colour. The person falls at ~8 s and stays down (fall alarm).
duration_s: 85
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
lighting:
  ambient: 0.12
  ir_level: 0.75
cameras:
  - {id: cam1, position: [0.1, 0.1, 2.4], look_at: [2.5, 2.0, 0.8], mode: ir, noise: 3.0}
  - {id: cam2, position: [4.9, 0.1, 2.4], look_at: [2.5, 2.0, 0.8], noise: 4.0, gain: 2.0}
  - {id: cam3, position: [4.9, 3.9, 2.4], look_at: [2.5, 2.0, 0.8], mode: ir, noise: 3.0}
  - {id: cam4, position: [0.1, 3.9, 2.4], look_at: [2.5, 2.0, 0.8], noise: 4.0, gain: 2.0}
people:
  - id: anna
    height: 1.62
    shirt: white
    trousers: grey
    hair: hair-grey
    start: {at: [1.2, 1.6], heading: 0}
    actions:
      - walk: {to: [3.6, 1.4], speed: 0.6}
      - wait: {until: 8.0}
      - fall: {direction: backward, duration: 1.0}
      - lie: 75
expect: {fall_alarm: true, people: 1}

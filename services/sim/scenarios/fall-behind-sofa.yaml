description: A person falls behind a free-standing sofa; the sofa hides the body from the two south cameras (cam1, cam2).
duration_s: 85
fps: 15
room:
  size: [6.0, 4.0, 2.7]
  floor: {texture: tiles, colour: [170, 160, 150]}
  furniture:
    - {id: sofa, kind: sofa, min: [2.0, 1.5, 0], max: [4.2, 2.4, 0.45], back: north, back_height: 0.45, colour: [60, 90, 130]}
    - {id: table, kind: table, min: [2.5, 0.4, 0], max: [3.7, 1.0, 0.45]}
  doors:
    - {id: hall, wall: west, at: 3.2}
people:
  - id: anna
    height: 1.66
    shirt: orange
    trousers: black
    start: {at: [5.2, 3.2], heading: 180}
    actions:
      - walk: {to: [4.0, 2.8], speed: 0.9}
      - turn: {heading: 90}
      - wait: {until: 6.0}
      - fall: {direction: left, duration: 1.0}
      - lie: 78
expect: {fall_alarm: true, people: 1, notes: "hidden from cam1/cam2 behind the sofa back; cam3/cam4 see the body"}

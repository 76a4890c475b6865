description: "Two people stand still while the cameras start (a restart: capture's first background holds them), one at a kitchen counter before the wall, one in the middle of the room; then each walks off (one bends down on the way) and stands elsewhere. No alarm; the places they stood must leave no phantom. Bench row stand-restart-go@5."
duration_s: 40
fps: 15
room:
  size: [6.0, 4.5, 2.6]
  floor: {texture: planks, colour: [140, 105, 80]}
  walls: [205, 205, 200]
  furniture:
    - {id: counter, kind: cabinet, min: [3.4, 3.9, 0], max: [5.9, 4.45, 0.9], colour: [185, 180, 170]}
    - {id: table, kind: table, min: [0.8, 0.6, 0], max: [1.8, 1.3, 0.74]}
    - {id: armchair, kind: chair, min: [4.9, 0.3, 0], max: [5.6, 1.0, 0.45], back: south, colour: [90, 70, 110]}
  doors:
    - {id: hall, wall: south, at: 3.0}
lighting:
  ambient: 0.7
people:
  - id: rose
    height: 1.58
    build: 0.95
    shirt: purple
    trousers: grey
    hair: hair-grey
    start: {at: [4.6, 3.6], heading: 90}
    actions:
      - stand: 14
      - walk: {to: [2.6, 2.6], speed: 0.6}
      - crouch: {style: bend, hold: 2}
      - walk: {to: [1.2, 2.2], speed: 0.6}
      - wait: {until: 40}
  - id: tom
    height: 1.86
    build: 1.1
    shirt: green
    trousers: black
    hair: hair-brown
    start: {at: [2.4, 1.6], heading: 0}
    actions:
      - stand: 22
      - walk: {to: [4.4, 1.9], speed: 0.8}
      - wait: {until: 40}
expect: {fall_alarm: false, people: 2}

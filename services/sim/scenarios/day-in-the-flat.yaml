description: "27 minutes of ordinary life in a studio flat (no alarm): asleep in the dark, lights on, cooking at the counter, eating at the table, a long sit on the sofa while a visitor comes in, sits and leaves, the lights off and on again, back to bed."
# The timeline (scenario seconds, approximate):
#      0- 253  rose lies down on the bed and sleeps; the lights go off at 10 s and on at 250 s
#    253- 482  she gets up, cooks at the counter (stands, steps along it, bends down once)
#    482- 735  she eats sitting at the table
#    735-1222  she sits on the sofa
#    900-1190  sam, a visitor, comes in through the hall door, stands and talks, sits in the
#              armchair beside the sofa for four minutes and leaves
#   1222-1450  rose makes tea at the counter, stands in the middle of the room, walks to the
#              wardrobe and back
#   1450-1470  the lights are off (she stands still in the dark)
#   1470-1620  she goes back to bed; the lights go off at 1590 s
# Long: benchmarks run it (bench/baselines); the tests only load it and render two frames.
duration_s: 1620
fps: 15
room:
  size: [7.0, 5.0, 2.7]
  floor: {texture: planks, colour: [150, 110, 75]}
  walls: [215, 210, 195]
  furniture:
    - {id: bed, kind: bed, min: [0.2, 3.3, 0], max: [2.2, 4.9, 0.5], colour: [210, 200, 220]}
    - {id: wardrobe, kind: wardrobe, min: [0.05, 1.6, 0], max: [0.6, 2.8, 2.0]}
    - {id: counter, kind: cabinet, min: [4.2, 4.35, 0], max: [6.9, 4.95, 0.9], colour: [190, 185, 175]}
    - {id: table, kind: table, min: [3.8, 1.8, 0], max: [4.8, 2.6, 0.74]}
    - {id: chair, kind: chair, min: [4.05, 1.15, 0], max: [4.5, 1.6, 0.45]}
    - {id: sofa, kind: sofa, min: [1.0, 0.1, 0], max: [3.0, 0.95, 0.45], back: south, colour: [120, 60, 50]}
    - {id: armchair, kind: chair, min: [3.4, 0.15, 0], max: [4.1, 0.85, 0.45], back: south, colour: [70, 90, 110]}
  doors:
    - {id: hall, wall: south, at: 6.2}
lighting:
  ambient: 0.9
  drift: 0.03
  drift_period_s: 300
  switches:
    - {at: 10.0, level: 0.08, ramp_s: 0.2}   # lights off: asleep
    - {at: 250.0, level: 0.9, ramp_s: 0.2}   # morning
    - {at: 1450.0, level: 0.08, ramp_s: 0.2}
    - {at: 1470.0, level: 0.9, ramp_s: 0.2}
    - {at: 1590.0, level: 0.08, ramp_s: 0.2}  # night
people:
  - id: rose
    height: 1.62
    build: 1.0
    shirt: purple
    trousers: grey
    hair: hair-grey
    start: {at: [2.6, 4.0], heading: 180}
    actions:
      - lie_down: {on: bed, duration: 250}
      - stand_up: 2
      # cooking
      - walk: {to: [3.5, 3.4], speed: 0.7}
      - walk: {to: [5.0, 3.9], speed: 0.7}
      - turn: {heading: 90}
      - stand: 90
      - walk: {to: [6.2, 3.9], speed: 0.5}
      - turn: {heading: 90}
      - crouch: {style: bend, hold: 3}
      - stand: 60
      - walk: {to: [5.0, 3.9], speed: 0.5}
      - turn: {heading: 90}
      - wait: {until: 478}
      # eating at the table (round it, east side)
      - walk: {to: [5.3, 1.0], speed: 0.7}
      - walk: {to: [4.27, 0.98], speed: 0.6}
      - sit: {on: chair, duration: 240}
      - stand_up: 1.5
      # the sofa, while the visitor comes and goes
      - walk: {to: [2.0, 1.4], speed: 0.7}
      - sit: {on: sofa, duration: 480}
      - stand_up: 1.5
      # tea
      - walk: {to: [3.5, 2.8], speed: 0.7}
      - walk: {to: [5.0, 3.9], speed: 0.7}
      - turn: {heading: 90}
      - stand: 40
      - walk: {to: [3.5, 3.0], speed: 0.7}
      - stand: 60
      - walk: {to: [1.5, 2.2], speed: 0.6}
      - walk: {to: [3.5, 3.0], speed: 0.6}
      - wait: {until: 1480}
      # to bed
      - walk: {to: [2.6, 4.0], speed: 0.6}
      - lie_down: {on: bed}
      - wait: {until: 1620}
  - id: sam
    height: 1.80
    build: 1.1
    shirt: orange
    trousers: black
    hair: hair-brown
    actions:
      - wait: {until: 900}
      - enter: {door: hall, speed: 1.0}
      - walk: {to: [5.4, 3.0], speed: 1.0}
      - walk: {to: [3.2, 2.9], speed: 1.0}
      - stand: 30
      - walk: {to: [3.75, 1.25], speed: 0.8}
      - sit: {on: armchair, duration: 240}
      - stand_up: 1.5
      - walk: {to: [3.5, 3.0], speed: 0.9}
      - walk: {to: [5.4, 3.0], speed: 1.0}
      - leave: {door: hall, speed: 1.0}
expect: {fall_alarm: false, people: 2, notes: "two people at most (rose and, 900-1190 s, sam); nobody falls; lying on the bed at the start and the end"}

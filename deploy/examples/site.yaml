# eldercare example site: a flat with a living room (4 cameras) and a bedroom (2 cameras).
# Check it with:   eldercare config check deploy/examples/site.yaml
# Every key:       eldercare config schema
# Units: metres and seconds. Room frame: x, y on the floor, z up, floor at z = 0.
# Secrets (Twilio credentials, the API token) never go here: see docs/CONFIG.md.

site: grandma-flat            # one word: it becomes part of every bus key
timezone: Europe/Madrid       # used by time windows (risky zones, daytime inactivity)

bus:
  mode: client                # client: talk to the Zenoh router of this box
  connect: [tcp/zenoh:7447]   # the router's address (the compose service "zenoh")

services:                     # HTTP ports for health, status, metrics and the REST APIs
  capture: {host: 0.0.0.0, port: 8100}   # camera i of the site listens on 8100 + i
  tracker: {host: 0.0.0.0, port: 8200}   # room i listens on 8200 + i
  alarm:   {host: 0.0.0.0, port: 8300}   # also serves the dashboard
  notify:  {host: 0.0.0.0, port: 8400}

storage:
  data_dir: /data             # SQLite databases (alarms, outbox); a Docker volume

rooms:
  - id: living
    name: Living room
    bounds: {min: [0, 0, 0], max: [5.0, 4.0, 2.6]}
    cameras:
      # Four cameras high in the corners, each looking at the middle of the room.
      - id: cam1
        source: rtsp://192.0.2.11:554/stream1      # RTSP over TCP
        resolution: [320, 240]                      # processing resolution (masks)
        fps: 15
        calibration: {file: calibration/living-cam1.yaml}   # OpenCV FileStorage
      - id: cam2
        source: http://192.0.2.12/axis-cgi/mjpg/video.cgi  # Axis MJPEG, as in the paper
        calibration: {file: calibration/living-cam2.yaml}
      - id: cam3
        source: rtsp://192.0.2.13:554/stream1
        calibration: {file: calibration/living-cam3.yaml}
      - id: cam4
        source: rtsp://192.0.2.14:554/stream1
        calibration: {file: calibration/living-cam4.yaml}
    zones:
      - {id: sofa, kind: rest, min: [0.3, 2.9], max: [2.3, 3.8]}   # lying on the sofa is normal
      - {id: front-door, kind: risky, min: [4.2, 0.0], max: [5.0, 0.8], active: ["23:00", "06:00"], dwell_s: 10}
      - {id: hall, kind: door, min: [4.0, -0.5], max: [5.2, 0.6]}  # people leave here (the zone reaches out through the door)

  - id: bedroom
    bounds: {min: [0, 0, 0], max: [3.5, 3.0, 2.5]}
    cameras:
      - id: cam1
        source: /dev/video0                         # a USB camera on the edge box
        colour: false                               # an IR night camera: motion only
        calibration:                                # inline calibration, same names as OpenCV
          image_size: [640, 480]
          K: [[320.0, 0.0, 319.5], [0.0, 320.0, 239.5], [0.0, 0.0, 1.0]]
          dist: [0, 0, 0, 0, 0]
          rvec: [2.092846702677835, -0.9689353861375023, 0.4543503221579788]
          tvec: [0.011553168717769569, 1.8583540167207195, 1.3624928890935708]
      - id: cam2
        source: rtsp://192.0.2.22:554/stream1
        calibration:
          image_size: [640, 480]
          K: [[320.0, 0.0, 319.5], [0.0, 320.0, 239.5], [0.0, 0.0, 1.0]]
          dist: []
          rvec: [1.9, 0.9, -0.5]
          tvec: [-1.8, 1.0, 2.2]
    zones:
      - {id: bed, kind: rest, min: [1.4, 0.8], max: [3.4, 2.4]}

rules:
  fall:
    floor_height_m: 0.45      # the tracked point of a person lying on the floor sits below this
    dwell_s: 60               # on the floor this long: the fall alarm is confirmed
  inactivity: {enabled: true, hours: 4, daytime: ["08:00", "22:00"]}
  camera_offline: {after_s: 120}

contacts:                     # called in this order until someone acknowledges
  - {id: daughter, name: Ana, phone: "+34600111222", language: es, channels: [sms, call]}
  - {id: neighbour, name: Luis, phone: "+34600333444", language: es, channels: [sms]}
  - {id: care-desk, name: Care desk, webhook_url: "https://care.example.org/hooks/eldercare", channels: [webhook]}

escalation:
  step_timeout_s: 300         # nobody acknowledged within 5 minutes: next contact
  max_rounds: 3

notify:
  twilio_from: "+15005550006"
  alarm_api_url: http://alarm:8300   # keypad acknowledgements go to the alarm service (its compose name)

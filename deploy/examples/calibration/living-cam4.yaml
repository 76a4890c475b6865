%YAML 1.2
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 320.00000000000006, 0., 319.5, 0., 320.00000000000006, 239.5,
       0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -0.050000000000000003, 0.01, 0., 0., 0. ]
rvec: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 1.0375441230269846, -2.1447098659742045, 1.2621638302418021 ]
tvec: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 3.1198490098374254, 0.96090405833453307, 3.2129745636236615 ]

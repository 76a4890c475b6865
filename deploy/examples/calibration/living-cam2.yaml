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
   data: [ 1.9126036116751761, 0.9252583151019238, -0.54451541324059283 ]
tvec: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -3.119849009837425, 0.26301471409312066, 4.4696046151742497 ]

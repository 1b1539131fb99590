# dense_field: a cluttered field (thesis figure 5.3) to test planning of complex paths and
# replanning as new obstacles come into view. 20 poles and boxes stand between 3.6 and
# 17 m north of home, within 6.5 m either side of the straight line (four of them near it).
# Every gap between two obstacles is at least 1.5 m (tests/sim/test_world_shipped.py checks
# it), so there is always a way through; most are taller than the 4 m planning box, a few
# (3.0-3.9 m) can be overflown.
name: dense_field
home: {lat_deg: 45.0628, lon_deg: 7.6590, alt_m: 240.0}
floor: true
ceiling_m: null
obstacles:
  - {type: cylinder, base_ned: [3.6, 0.6, 0], radius_m: 0.24, height_m: 3.9}
  - {type: box, center_ned: [3.7, -4.0, -1.5], size_m: [0.7, 0.8, 3.0], yaw_deg: 60}
  - {type: cylinder, base_ned: [4.9, -1.6, 0], radius_m: 0.35, height_m: 4.7}
  - {type: cylinder, base_ned: [5.6, 4.1, 0], radius_m: 0.44, height_m: 4.4}
  - {type: cylinder, base_ned: [6.1, -5.7, 0], radius_m: 0.38, height_m: 4.7}
  - {type: cylinder, base_ned: [6.5, 0.2, 0], radius_m: 0.16, height_m: 4.3}
  - {type: cylinder, base_ned: [7.9, 2.9, 0], radius_m: 0.17, height_m: 5.0}
  - {type: box, center_ned: [8.3, 5.8, -2.45], size_m: [0.8, 0.7, 4.9], yaw_deg: 30}
  - {type: cylinder, base_ned: [8.8, -1.7, 0], radius_m: 0.21, height_m: 3.9}
  - {type: box, center_ned: [9.1, -5.2, -1.8], size_m: [0.7, 1.1, 3.6], yaw_deg: 15}
  - {type: cylinder, base_ned: [10.0, 0.3, 0], radius_m: 0.3, height_m: 3.9}
  - {type: cylinder, base_ned: [11.5, -1.6, 0], radius_m: 0.22, height_m: 3.6}
  - {type: cylinder, base_ned: [12.3, 0.6, 0], radius_m: 0.24, height_m: 4.8}
  - {type: cylinder, base_ned: [12.3, 3.9, 0], radius_m: 0.41, height_m: 4.7}
  - {type: cylinder, base_ned: [13.0, -6.2, 0], radius_m: 0.43, height_m: 4.3}
  - {type: cylinder, base_ned: [14.0, -2.0, 0], radius_m: 0.28, height_m: 4.2}
  - {type: box, center_ned: [14.7, 6.0, -1.8], size_m: [0.5, 0.8, 3.6], yaw_deg: 0}
  - {type: cylinder, base_ned: [15.1, -4.5, 0], radius_m: 0.41, height_m: 4.3}
  - {type: box, center_ned: [15.4, 1.8, -2.0], size_m: [0.6, 1.0, 4.0], yaw_deg: 30}
  - {type: cylinder, base_ned: [17.0, -6.2, 0], radius_m: 0.2, height_m: 4.2}

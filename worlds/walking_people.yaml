# walking_people: moving obstacles (thesis figure 5.2). Two 0.5 x 0.5 x 1.8 m people walk
# back and forth across the straight line north of home, at 1.2 m/s (6 m north) and
# 0.8 m/s (11 m north), out of step with each other. Tests that the map perceives moving
# obstacles, clears the space they leave behind, and that replanning copes with a path that
# was free a moment ago. Their heads are at 1.8 m: a mission at 2-3 m passes just above them
# only if it stays high, so the camera sees them whatever the altitude.
name: walking_people
home: {lat_deg: 45.0628, lon_deg: 7.6590, alt_m: 240.0}
floor: true
ceiling_m: null
obstacles: []
moving:
  - name: person1
    shape: {type: box, size_m: [0.5, 0.5, 1.8]}
    path_ned: [[6.0, -4.0, -0.9], [6.0, 4.0, -0.9]]
    speed_m_s: 1.2
  - name: person2
    shape: {type: box, size_m: [0.5, 0.5, 1.8]}
    path_ned: [[11.0, 5.0, -0.9], [11.0, -5.0, -0.9]]
    speed_m_s: 0.8

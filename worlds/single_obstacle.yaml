# single_obstacle: the simplest avoidance case (the thesis's first test world, chapter 5.2).
# One 1 x 4 x 3 m box stands across the straight line north of home, 8 m away: a mission
# flying north at 2-3 m must detect it in time and go round it (either side, 2 m of box each
# way) or over it (top at 3 m). Sized for a 20 x 20 x 4 m planning box.
name: single_obstacle
home: {lat_deg: 45.0628, lon_deg: 7.6590, alt_m: 240.0}
floor: true
ceiling_m: null
obstacles:
  - {type: box, center_ned: [8.0, 0.0, -1.5], size_m: [1.0, 4.0, 3.0], yaw_deg: 0}

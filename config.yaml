# avoidd configuration. Every key is listed with its default, which flies the simulator demo.
# A key that is misspelt, out of range or of the wrong type stops start-up with an error
# naming it; check a file without starting the daemon with: avoidd check-config FILE

link:
  # Where the autopilot is. One of:
  #   /dev/ttyTHS1:921600         serial device and baud rate
  #   serial:/dev/ttyACM0:115200  the same; the baud defaults to 57600 when omitted
  #   udpin:HOST:PORT             listen for the autopilot (udp:HOST:PORT means the same)
  #   udpout:HOST:PORT            send to the autopilot
  #   tcp:HOST:PORT               connect to the autopilot
  #   tcpin:HOST:PORT             accept a connection from the autopilot
  url: "udpin:127.0.0.1:14551"
  # Our MAVLink system id, 0..255; 0 = use the autopilot's, learnt from its HEARTBEAT.
  system_id: 0
  # Our MAVLink component id, 1..255; 196 = MAV_COMP_ID_OBSTACLE_AVOIDANCE.
  component_id: 196
  # System id of the autopilot to follow, 0..255; 0 = the first autopilot heard.
  autopilot_system_id: 0
  # Component id of the autopilot, 1..255; 1 = MAV_COMP_ID_AUTOPILOT1.
  autopilot_component_id: 1
  # System ids (1..255) of the ground stations on the link; 255 = Mission Planner's and
  # MAVProxy's. Only the autopilot's messages change what avoidd knows; a message from a
  # system that is neither the autopilot's nor listed here is dropped and counted.
  gcs_system_ids: [255]
  # Seconds without an autopilot HEARTBEAT before the link counts as lost, 0.5..30.
  heartbeat_timeout_s: 2.0
  # Rate (Hz) of LOCAL_POSITION_NED requested with SET_MESSAGE_INTERVAL, 1..200.
  pose_rate_hz: 30.0
  # Rate (Hz) of ATTITUDE requested with SET_MESSAGE_INTERVAL, 1..200.
  attitude_rate_hz: 30.0
  # Seconds to wait for a COMMAND_ACK before resending a command, 0.05..10.
  command_timeout_s: 1.0
  # Times an unacknowledged command is resent before giving up, 0..10.
  command_retries: 3
  # MAVLink 2 signing key file; "" = no signing. With a key every message sent is signed and
  # a message received without a valid signature is dropped. The file holds 64 hex digits
  # (the key), or one line of passphrase (hashed with SHA-256 into the key, as Mission
  # Planner and MAVProxy do), or exactly 32 raw bytes; it must be private to its owner
  # (chmod 600), or start-up stops. Use the same key in ArduPilot and the ground station.
  signing_key_file: ""
  # true or false: with a signing key, still accept unsigned messages (while changing a
  # fleet over to signing); what avoidd sends is signed either way.
  accept_unsigned: false

mission:
  # true or false: selecting AUTO on the transmitter or GCS also starts the avoidd mission
  # (the daemon then switches the vehicle to GUIDED and flies the mission itself).
  start_on_auto: false
  # Seconds between re-downloads of the autopilot's mission to detect changes, 0.5..600.
  refresh_interval_s: 5.0
  # Seconds before a mission item request is retried during download, 0.05..10.
  item_timeout_s: 0.5
  # Retries per mission item during download, 0..20.
  item_retries: 5
  # Metres: a waypoint counts as reached within this distance, 0.05..10.
  acceptance_radius_m: 0.3
  # Metres, 1..100000: a mission with an item further than this from the item before it
  # (or from home) is refused as a whole, as is one above planning.max_altitude_m.
  max_leg_m: 300.0

guidance:
  # Rate (Hz) of the position/velocity setpoint stream in GUIDED, 1..100.
  setpoint_rate_hz: 20.0
  # Horizontal cruise speed in m/s, 0.1..20, at most max_speed_m_s; a mission's
  # DO_CHANGE_SPEED overrides it in flight. Faster than the vehicle can stop in within the
  # camera's range (perception.max_depth_m, after a map's latency: about 3.5 m/s with 5 m)
  # it flies at that speed instead, and the GCS sees AVD_CAPWHY 4.
  cruise_speed_m_s: 3.0
  # Hard limit on commanded speed in m/s, 0.1..30.
  max_speed_m_s: 8.0
  # Limit on commanded acceleration in m/s^2, 0.1..20.
  max_accel_m_s2: 2.0
  # Metres: take-off is complete within this distance of the target altitude, 0.05..5.
  takeoff_alt_tolerance_m: 0.3
  # How setpoints follow the path: smooth (the planned path as one time-parameterised
  # trajectory with speed, acceleration and corner limits, position + velocity targets) or
  # thesis (the thesis's method, for comparison: one waypoint at a time as a position target,
  # the next once within thesis_accept_m, map updates at 2 Hz).
  mode: "smooth"
  # Limit on the commanded yaw rate in degrees per second, 5..360. The vehicle yaws along
  # its path so the forward-looking camera sees where it goes.
  yaw_rate_deg_s: 90.0
  # Metres: the position target runs at most this far ahead of the vehicle, 0.2..10, so a
  # target left behind by a dead daemon is never far from where the vehicle can stop.
  max_lead_m: 2.0
  # Metres, 0..5: on a slow link (a telemetry radio) every pose arrives late and every
  # setpoint takes effect late; the speed is capped so the vehicle flies at most this far in
  # one round trip (measured by TIMESYNC): 0.4 s of round trip caps it at 0.75 m/s. 0 = no cap.
  latency_budget_m: 0.3
  # Metres, 0..10: on a CPU short of time perception falls behind, and what the vehicle
  # knows of the space ahead is the newest map as its last frame showed it. From that frame
  # until the next map is acted on (the map's age when it reaches guidance plus the time
  # between maps) the vehicle flies blind; the speed is capped so that stretch is at most
  # this long, and so the vehicle could still stop inside the space that map saw free:
  # maps 0.5 s old and 0.5 s apart cap it at 1.5 m/s. 0 = no cap.
  map_budget_m: 1.5
  # Metres: in thesis mode the next path waypoint is sent within this distance, 0.05..2.
  thesis_accept_m: 0.15
  # What the path is sent as: position_velocity (position targets with the path's velocity
  # as feed-forward, tracked by the autopilot's position controller) or velocity (velocity
  # targets: the companion tracks the path, over the link). ArduPilot's simple avoidance
  # (the backstop) limits GUIDED velocity targets only, so only velocity makes the backstop
  # stop the vehicle; GUID_TIMEOUT stops it if the daemon dies. Thesis mode's position-only
  # targets and every hold are sent as they are either way.
  target: "position_velocity"
  # With target velocity: metres per second asked for per metre the vehicle is off the path
  # reference, 0.2..3 (1/s). Keep it well below the autopilot's own velocity loop: each
  # correction acts a link round trip late, and a high gain on a slow link oscillates.
  velocity_gain: 1.0

camera:
  # Where depth frames come from: sim (the simulator's camera socket), v4l2 (the depth node
  # of a RealSense D4xx through V4L2), replay (a recording made with `avoidd record`, or a
  # folder of 16-bit PNGs), or none. With none the map stays empty and unknown, so the
  # daemon never flies into space it has not seen.
  source: "sim"
  # Unix socket of the simulator's camera (`avoidd sim --camera-socket`).
  sim_socket: "/tmp/avoidd-camera.sock"
  # V4L2 device of the depth stream; `v4l2-ctl --list-devices` lists the RealSense nodes
  # and `v4l2-ctl -d /dev/videoN --list-formats` shows which one offers Z16.
  device: "/dev/video2"
  # Recording folder or PNG folder for source: replay.
  replay_path: ""
  # Depth image width in pixels, 16..1280.
  width: 640
  # Depth image height in pixels, 16..800.
  height: 480
  # Frames per second requested from a v4l2 camera, 1..90.
  fps: 30
  # Depth intrinsics in pixels. For a real camera read them off with
  # `rs-enumerate-devices -c` (the "Intrinsic of Depth" block for your resolution: fx, fy,
  # ppx = cx, ppy = cy). The defaults are a D435 at 640x480.
  # Focal length x.
  fx: 382.0
  # Focal length y.
  fy: 382.0
  # Principal point x.
  cx: 320.0
  # Principal point y.
  cy: 240.0
  # Metres per depth unit ("Depth Scale" in rs-enumerate-devices; 0.001 on a D4xx).
  depth_scale_m: 0.001
  # Seconds from exposure to arrival, subtracted from v4l2 frame stamps, 0..0.5.
  latency_s: 0.0
  # Camera position in the body frame in metres, -2..2: forward of the body origin,
  mount_x_m: 0.10
  # right of it,
  mount_y_m: 0.0
  # and below it (negative: above; a camera exactly at the body origin of a landed vehicle
  # would sit on the ground).
  mount_z_m: -0.10
  # Camera orientation from looking straight forward, in degrees: roll about the optical
  # axis (-180..180),
  mount_roll_deg: 0.0
  # pitch, up positive (-90..90),
  mount_pitch_deg: 0.0
  # yaw, right positive (-180..180); 90 = looking right.
  mount_yaw_deg: 0.0

perception:
  # Metres: closer depths are dropped, 0.05..5 (below max_depth_m).
  min_depth_m: 0.3
  # Metres: further depths are dropped, 0.5..20.
  max_depth_m: 5.0
  # Median filter size on the depth image: 0 (off), 3 or 5.
  median_ksize: 5
  # A pixel further than this many metres per metre of depth from its neighbours is a
  # flying pixel (a stereo artefact at depth edges) and is dropped, 0.01..1.
  flying_pixel_m: 0.1
  # Keep every n-th pixel in each direction: 1, 2 or 4.
  decimation: 2
  # Voxels (at map.resolution_m) with fewer points than this are treated as noise, 1..50.
  min_points_per_voxel: 2
  # Half extents in metres of the box around the body origin whose points are the airframe
  # itself (props, legs), 0..2: forward,
  airframe_half_x_m: 0.35
  # sideways,
  airframe_half_y_m: 0.35
  # and vertical.
  airframe_half_z_m: 0.2
  # Metres: points this close to the ground are dropped while the vehicle is near it, so the
  # take-off pad is not an obstacle, 0..1.
  ground_clearance_m: 0.15
  # Seconds: a frame with no vehicle pose this close in time is dropped, 0.005..0.5.
  pose_tolerance_s: 0.05
  # Seconds a frame waits for the pose at its time, 0.05..2: poses come over MAVLink, and a
  # slow link (a radio, 100 ms or more) delivers them after the frame.
  pose_wait_s: 0.5
  # Metres, 0..10: large patches of pixels with no depth at all (open space beyond the
  # camera's reach, mostly sky) prove this much space along their rays empty. Without it the
  # space at the vehicle's own altitude ahead is never seen in open country. A black,
  # glossy or textureless surface also returns no depth: lower this, or set 0, where such
  # surfaces are near the flight path.
  no_return_free_m: 3.5

map:
  # Voxel size of the OctoMap in metres, 0.02..1 (the thesis used 0.1).
  resolution_m: 0.1
  # Occupancy probability of a hit, 0.51..0.99.
  prob_hit: 0.7
  # Occupancy probability of a miss, 0.01..0.49.
  prob_miss: 0.4
  # Lower clamping probability, 0.001..0.49.
  clamping_min: 0.12
  # Upper clamping probability, 0.51..0.999.
  clamping_max: 0.97
  # Metres: rays carve free space up to this range, 0.5..20.
  max_range_m: 5.0
  # Rolling window kept around the vehicle in metres, so memory stays bounded on long
  # flights: north extent, 4..200,
  window_x_m: 20.0
  # east extent, 4..200,
  window_y_m: 20.0
  # and height, 2..100.
  window_z_m: 8.0
  # Seconds after which voxels of an obstacle that moved away, and that new rays show free,
  # are gone, 0.1..10.
  dynamic_clear_s: 1.0
  # Map snapshots per second handed to the planner, 0.5..30. Each one re-checks the path.
  snapshot_rate_hz: 10.0

planning:
  # Path planner (OMPL): informed_rrt_star, rrt_connect, aorrtc or bit_star; straight_line
  # ignores the map (tests only). Every planner first tries the straight line, then finds a
  # fast safe path with RRT-Connect, then shortens it with the chosen planner.
  planner: "informed_rrt_star"
  # Metres: the longest motion the planner adds to its tree, 0.2..50 (the thesis: 4).
  range_m: 4.0
  # Informed-RRT* rewiring radius factor, 1..10 (the thesis: 1.5).
  rewire_factor: 1.5
  # The drone as a box, real size plus margin, in metres (the thesis: 0.8 x 0.8 x 0.5):
  # length 0.1..5,
  box_x_m: 0.8
  # width 0.1..5,
  box_y_m: 0.8
  # and height 0.05..5.
  box_z_m: 0.5
  # Metres of the box on each side that are margin, 0..1: the airframe is the box less
  # twice this, and a flight's clearance is measured from the airframe.
  margin_m: 0.1
  # How the box is checked: "oriented" plans for the disc it sweeps at any yaw where that
  # finds a way, and faces the box along the path, as the vehicle's yaw does, only where
  # the disc finds none or a much longer one (its width across a 1.2 m window or a 1.6 m
  # corridor, and every heading it sweeps where the path turns; never while the position's
  # measured noise exceeds half the margin). "disc" checks only the disc (its diagonal
  # across everything: a 0.8 m box needs a 1.3 m window).
  footprint: "oriented"
  # The planning state space, a box around the vehicle and its goal, in metres (the thesis:
  # 20 x 20 x 4): length 2..200,
  state_box_x_m: 20.0
  # width 2..200,
  state_box_y_m: 20.0
  # and height 1..100.
  state_box_z_m: 4.0
  # Metres above home: paths stay above this, 0..100 (below max_altitude_m),
  min_altitude_m: 0.8
  # and below this, 0.5..1000.
  max_altitude_m: 30.0
  # Metres: paths stay within this distance of home, 0..100000; 0 = no fence.
  fence_radius_m: 0.0
  # Metres: a start or goal inside an obstacle moves to the nearest free state within this
  # distance, 0..10 (the thesis's fixInvalidInputStates).
  repair_radius_m: 1.5
  # Seconds for the first safe path, 0.005..10.
  feasible_budget_s: 0.08
  # Seconds then spent shortening it, 0..10; the better path replaces the first in flight.
  refine_budget_s: 0.1
  # Seconds of Informed-RRT* per plan in thesis mode, 0.05..30.
  thesis_solve_s: 1.0
  # Metres of the path ahead re-checked on every map update, 1..200.
  lookahead_m: 12.0
  # Metres off the path at which the vehicle replans from where it is, 0.2..20.
  stray_m: 1.0
  # Seconds: after a failed plan the vehicle holds and retries after this, 0.1..60.
  retry_s: 1.0
  # Track what moves in the map (people, cars), stop short of where it will be over the
  # next seconds and step out of its way when it comes at the vehicle.
  predict_movers: true
  # m/s, 0.3..20: cruise at most this for 20 s after something was seen to move. A mover
  # crossing from beside the camera's view is mapped within its range (perception.max_depth_m)
  # and tracked a few maps later; slower, the vehicle can still stop short of it.
  mover_speed_m_s: 2.0
  # The leash on wandering. A leg that has flown this many times its straight length (plus
  # 5 m) and got no closer for 5 s, 1.5..100,
  max_detour: 4.0
  # or has got no closer to its goal by 0.5 m for this many seconds, 5..3600, holds, and the
  # ground station is told `avoidd: no way found to item N: holding`.
  no_progress_s: 30.0

safety:
  # The failsafe ladder. When an input gets older than its limit the vehicle brakes to a
  # hold and the reason goes to the ground station as a STATUSTEXT; when the autopilot's
  # HEARTBEAT is missing for link.heartbeat_timeout_s the daemon sends nothing to fly with,
  # and after the link returns it flies on only if the vehicle is still in GUIDED.
  # Seconds without a depth frame, 0.05..5; 0.3 brakes within 0.5 s of the camera dropping.
  # Frames that come slowly but steadily (a CPU short of time) are lost only once three of
  # their own intervals late, and at most five times this; the speed cap on slow maps
  # (guidance.map_budget_m) slows the vehicle meanwhile.
  camera_timeout_s: 0.3
  # Seconds of depth frames repeating bit for bit (a hung driver; a real camera's noise
  # never repeats), 0..5; 0 turns the check off, for a simulated camera without noise.
  camera_frozen_s: 0.3
  # Seconds without a LOCAL_POSITION_NED, 0.05..5; keep it above 1/link.pose_rate_hz.
  pose_timeout_s: 0.5
  # Metres: a step of the position estimate that the reported velocity does not explain (a
  # GPS glitch, an EKF reset), 0..20; 0 turns the check off. The vehicle holds and the map
  # is cleared, since what it holds was mapped in the old frame.
  pose_jump_m: 1.0
  # Seconds held after a pose jump while the map is rebuilt, 0.1..10.
  pose_settle_s: 1.0
  # Seconds without a new map for the planner, 0.1..10; keep it above 1/map.snapshot_rate_hz.
  # As for the camera, maps slow but steady are stale only three of their intervals late,
  # and at most five times this.
  map_timeout_s: 1.0
  # Seconds without an answer from the planner process before it is restarted, 0.2..30.
  planner_timeout_s: 2.0
  # How to hold: position (a zero-velocity target in GUIDED, which keeps the mission) or
  # brake (ArduPilot's BRAKE mode).
  hold_kind: "position"

backstop:
  # The autopilot as a backstop: OBSTACLE_DISTANCE (72 sectors of 5 degrees around the
  # vehicle, from the same depth frames) for ArduPilot's proximity library, so its simple
  # avoidance can still stop the vehicle. Set PRX1_TYPE 2 and AVOID_ENABLE on the autopilot
  # (see the README); ArduPilot applies it in LOITER and to GUIDED velocity targets only.
  # true or false: stream OBSTACLE_DISTANCE.
  obstacle_distance: true
  # Messages per second, 10..30 (at most one per depth frame); ArduPilot drops the data
  # after 0.5 s without one.
  rate_hz: 10.0
  # Metres, 0.1..2: points this far above or below the vehicle (levelled) are obstacles;
  # the ground and the ceiling beyond are not.
  band_half_height_m: 0.5
  # Metres, 1..10: horizontal range reported. Simple avoidance plans to brake at 1 m/s^2, so
  # it stops from at most sqrt(2 * (max_range_m - AVOID_MARGIN - 0.5)) m/s: 3.7 m/s at 8 m
  # with AVOID_MARGIN 0.7.
  max_range_m: 8.0

recording:
  # The service's own flight logs, for a user to send: one tlog per flight, from arming to
  # disarming, holding what avoidd received and sent, stamped with the wall clock, named by
  # its UTC start (2026-05-01_14-03-27Z.tlog). Mission Planner, MAVExplorer and mavlogdump
  # open them. `avoidd record` is the other way: one folder, depth frames too.
  # true or false: write them. A folder that cannot be written is said once at start-up;
  # avoidd then flies without them.
  flight_logs: true
  # Absolute path. avoidd.service may write only under /var/lib/avoidd (StateDirectory)
  # and /var/log/avoidd (LogsDirectory).
  folder: "/var/lib/avoidd/flights"
  # Megabytes, 1..1000000: the flight logs together stay under this; the oldest flights
  # are deleted first (other files in the folder are left alone). At the simulator's message
  # rates a flight logs about 18 MB an hour, 25 with OBSTACLE_DISTANCE at 10 Hz (a real
  # autopilot streams more); one flight alone over the cap stops being logged there.
  max_total_mb: 1000.0

gcs:
  # What the ground station sees of avoidd and may tune (see the README, "From the ground
  # station"). NAMED_VALUE_FLOAT messages per second, 0..2; 0 = off. Each time five values
  # go (clearance, state, speed cap and its reason, map age): 150 bytes, 3 % of a 57600-baud
  # radio at 1 Hz.
  named_value_rate_hz: 1.0
  # Absolute path, or "" = not kept: where the values a GCS sets as parameters of avoidd's
  # component (AVD_CRUISE_SPD, AVD_MAP_BUDGET, AVD_MARGIN) are kept. It is read after this
  # file, so they win over it; it may hold only those three settings. avoidd.service may
  # write only under /var/lib/avoidd.
  params_file: "/var/lib/avoidd/params.yaml"
view:
  # The live 3D view (pip install 'avoidd[view]'): a Foxglove WebSocket server that Foxglove
  # or Lichtblick connect to (ws://HOST:PORT), streaming the vehicle's pose and track, the
  # depth image, the occupied voxels near the vehicle, the planned path and its reference
  # point, the OBSTACLE_DISTANCE sectors, and the health state and holds.
  # true or false: serve it. Off by default; without the extra, true stops start-up.
  enabled: false
  # Host name or address the server listens on: 127.0.0.1 for this computer only, 0.0.0.0
  # for a ground station on the network (anyone who reaches the port sees the stream).
  host: "127.0.0.1"
  # 0..65535: the WebSocket port; 0 takes any free one (the log says which).
  port: 8765
  # Per second, 0.2..10: scene updates (pose, path, sectors, health); the map and the depth
  # image go at most this often, the track at a quarter of it.
  rate_hz: 2.0
  # kbit/s, 8..100000: the whole stream stays under this (a telemetry-grade radio must not
  # be saturated); a message that would pass it is dropped, never queued.
  max_kbit_s: 200.0
  # Metres, 0.5..50: occupied voxels within this distance of the vehicle are shown.
  voxel_radius_m: 6.0
  # 10..100000: at most this many voxels in one map message, the nearest first.
  max_voxels: 3000
  # Pixels, 16..1280: the depth image is decimated to at most this wide.
  image_width_px: 160
  # Path ending in .mcap: also record the stream there; "" records nothing. A file already
  # there is kept, and the new one gets the UTC time in its name (view-2026-05-01_14-03-27Z
  # .mcap). Foxglove, Lichtblick and the `mcap` library read it.
  mcap_file: ""

logging:
  # Least severe level logged to stderr (the journal under systemd):
  # debug, info, warning or error.
  level: "info"

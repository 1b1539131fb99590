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

guidance:
  # Rate (Hz) of the position/velocity setpoint stream in GUIDED, 1..100.
  setpoint_rate_hz: 20.0
  # Horizontal cruise speed in m/s, 0.1..20, at most max_speed_m_s; a mission's
  # DO_CHANGE_SPEED overrides it in flight.
  cruise_speed_m_s: 3.0
  # Hard limit on commanded speed in m/s, 0.1..30.
  max_speed_m_s: 8.0
  # Limit on commanded acceleration in m/s^2, 0.1..20.
  max_accel_m_s2: 2.0
  # Metres: take-off is complete within this distance of the target altitude, 0.05..5.
  takeoff_alt_tolerance_m: 0.3

planning:
  # Path planner: straight_line (more planners come later).
  planner: "straight_line"

logging:
  # Least severe level logged to stderr (the journal under systemd):
  # debug, info, warning or error.
  level: "info"

# gib_ros parameters: ros2 run gib_ros gib_simulator --ros-args --params-file params.yaml
# "/**/<node>" matches the node in any namespace (e.g. -r __ns:=/skillet).
# Every value here is also the built-in default; the nodes run without this file.
/**/gib_simulator:
  ros__parameters:
    rate_hz: 60.0              # steps per second, dt = 1 / rate_hz        [1, 1000]
    keepalive_s: 1.0           # republish an unchanged height field this often, s [0.01, 3600]
    marker_rate_hz: 10.0       # gib/markers at most this often, when the field changed [0.1, 100]
    frame_id: container        # header.frame_id of gib/height_field, gib/markers, gib/grid_info
    step_on_pose: false        # also step as soon as a pose arrives (benchmarks); read-only
    start_paused: false        # start paused (gib/pause false resumes, gib/step steps); read-only
    container:
      shape: circle            # circle | polygon
      radius: 0.13             # m (circle)                                  [0.005, 5]
      sides: 64                # sides of the circle's polygon                [3, 4096]
      vertices: [-0.12, -0.12, 0.12, -0.12, 0.12, 0.12, -0.12, 0.12]  # m, flat x0 y0 x1 y1 ... (polygon)
      wall_height: 0.05        # m                                           [0.001, 2]
    resolution: 0.013          # m, cell size                                [0.0005, 1]
    resolution_auto: false     # pick the coarsest grid within 5 % of the reference instead
    material: fried_rice       # preset name in materials.yaml
    collapse_model: ts         # ts (paper section III) | local (section II.C)
    initial_heights: ""        # .npy (rows, cols) heights in m; "" = default skillet of fried rice
    tool:                      # the cookware on tool/pose (container frame)
      shape: blade             # blade (a spatula) | disc (a ladle's back)
      width: 0.08              # m, blade along its edge                     [0.002, 1]
      thickness: 0.002         # m, blade                                    [0.0005, 0.1]
      radius: 0.04             # m, disc                                     [0.002, 0.5]
      timeout_s: 0.5           # no tool/pose for this long lifts it out, s  [0.01, 3600]

/**/wiimote_bridge:
  ros__parameters:
    source: stdin              # stdin | imu; read-only
    rate_hz: 30.0              # container/pose per second                   [0.5, 1000]
    max_tilt_deg: 60.0         # clamp of the total tilt, deg                [0, 90]
    frame_id: world            # header.frame_id of container/pose
    tool_frame_id: container   # header.frame_id of tool/pose (the simulator's frame_id)
    line_period_s: 0.1         # stdin: one data line per this many s        [0, 3600]
    imu:
      lowpass_alpha: 0.3       # weight of a new accepted reading (1 = no filter) [0.001, 1]
      tolerance: 0.15          # reject |a| off 1 g by more than this fraction   [0.001, 10]
      axis_signs: [1.0, 1.0, 1.0]  # sign of x, y, z (each 1.0 or -1.0)
      gravity: 9.80665         # 1 g in m/s^2

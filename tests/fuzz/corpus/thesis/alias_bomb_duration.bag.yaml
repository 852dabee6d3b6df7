computed_dmp: !!python/object/new:dmp.srv._LearnDMPFromDemo.LearnDMPFromDemoResponse
  state:
  - - !!python/object/new:dmp.msg._DMPData.DMPData
      state:
      - 100.0
      - 20.0
      - !!python/tuple [0.1, -0.2, 0.3, -0.1]
      - !!python/tuple []
      - !!python/tuple []
    - !!python/object/new:dmp.msg._DMPData.DMPData
      state:
      - 100.0
      - 20.0
      - !!python/tuple [0.1, -0.2, 0.3, -0.1]
      - !!python/tuple []
      - !!python/tuple []
    - !!python/object/new:dmp.msg._DMPData.DMPData
      state:
      - 100.0
      - 20.0
      - !!python/tuple [0.1, -0.2, 0.3, -0.1]
      - !!python/tuple []
      - !!python/tuple []
    - !!python/object/new:dmp.msg._DMPData.DMPData
      state:
      - 100.0
      - 20.0
      - !!python/tuple [0.1, -0.2, 0.3, -0.1]
      - !!python/tuple []
      - !!python/tuple []
    - !!python/object/new:dmp.msg._DMPData.DMPData
      state:
      - 100.0
      - 20.0
      - !!python/tuple [0.1, -0.2, 0.3, -0.1]
      - !!python/tuple []
      - !!python/tuple []
    - !!python/object/new:dmp.msg._DMPData.DMPData
      state:
      - 100.0
      - 20.0
      - !!python/tuple [0.1, -0.2, 0.3, -0.1]
      - !!python/tuple []
      - !!python/tuple []
  - 1.0
duration: [&a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol], &a1 [*a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0], &a2 [*a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1], &a3 [*a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2], &a4 [*a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3], &a5 [*a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4], &a6 [*a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5], &a7 [*a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6], &a8 [*a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7]]
final_pose: [0.2, -1.3708, 1.7708, -1.3708, -1.3708, 0.2]
initial_pose: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
name: !!python/unicode 'fuzz_demo.bag'

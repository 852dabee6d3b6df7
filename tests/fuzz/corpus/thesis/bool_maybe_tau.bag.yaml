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
  - !!bool maybe
duration: 1.02
final_pose: [0.2, -1.3708, 1.7708, -1.3708, -1.3708, 0.2]
initial_pose: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
name: !!python/unicode 'fuzz_demo.bag'

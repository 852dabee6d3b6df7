{format: kinteach-recording, format_version: 1, robot: ur5, joint_names: 6, rate_hz: 125.0, scene: '', notes: '', started: ''}

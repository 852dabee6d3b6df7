kinteach-motion

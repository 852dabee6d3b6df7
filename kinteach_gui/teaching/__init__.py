"""Learning and planning, Qt-free: what the Learn and Execute tabs and the command line both do."""

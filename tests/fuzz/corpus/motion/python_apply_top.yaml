!!python/object/apply:os.system ['touch pwned kinteach-motion']

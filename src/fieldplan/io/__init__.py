"""MoveIt planning-scene and motion-request files, MotionBenchMaker archives."""

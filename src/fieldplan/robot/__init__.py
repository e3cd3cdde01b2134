"""Robot models: URDF/SRDF parsing, meshes, other loaders, and forward kinematics."""

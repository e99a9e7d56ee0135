"""Object library (procedural, pybullet_data meshes, user meshes) and mesh processing."""

"""The room and its light: grid and obstacles, the ray-marching light model, its
transport basis, and the seeded task levels."""

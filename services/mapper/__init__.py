"""The mapper: occupancy map, frontiers and 3-D object instances from RGB-D and pose."""

# The Python module tiltopt (being written).

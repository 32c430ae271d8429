"""E-StopMotion core: plain numpy/scipy/libigl geometry, no Blender.

Arrays in, arrays out: vertices are ``(N, 3) float64``, faces ``(M, 3)`` integer
arrays of vertex indices. Results are dataclasses; nothing here keeps global
state, so every function can be tested and benchmarked without bpy.
"""

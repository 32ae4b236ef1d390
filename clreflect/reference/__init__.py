"""The independent references: the exact ray-traced truth (NumPy float64 + trimesh ray
queries), NumPy restatements of the kernels' cube-map addressing and lookups, accuracy
measures and `quality = "auto"` calibration. Needs the `[reference]` extra (scipy, rtree,
embreex); never imported by host/ or by the render path except for `quality = "auto"`."""

"""File I/O: scene files (TOML), mesh, texture and cube-map loaders. Builds `clreflect.scene.model`
objects from files; imported by the CLI, the built-in scenes and the studies, never by host/."""

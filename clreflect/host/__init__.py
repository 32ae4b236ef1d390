"""The host runtime: the only code in clreflect that imports pyopencl."""

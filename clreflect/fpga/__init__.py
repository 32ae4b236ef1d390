"""For FPGA porters: the resource model, kernel export for offline compilers, the
portable-subset lint and the `clreflect tune` knob search. Imported by the CLI and the
bench, never by the render path."""

"""Studies built on the renderer and the references: the stability sweeps (where each
method fails) and the paper's figures. Imported only by the CLI."""

"""The ``hrc`` command line: the parser and ``main`` (main), the progress bar (progress),
and the subcommands that drive the cell (cell) and the cell model (model). Other
subcommands register from their own subpackages (experiment, space, view, ...)."""

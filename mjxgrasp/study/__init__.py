"""Studies: the sweep loop over sizes and seeds with resume, merge, engine check and pictures
(run), and the command line's arguments (cli). Imports everything below; the CLI itself is
mjxgrasp.sweep."""

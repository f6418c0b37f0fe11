"""The `alec` command line (`cli.main:app`): the top layer, the one that may import every other."""

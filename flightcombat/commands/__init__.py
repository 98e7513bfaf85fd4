"""CLI subcommands, one module each; see :mod:`flightcombat.cli`."""

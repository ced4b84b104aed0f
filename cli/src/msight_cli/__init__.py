"""The ``msight`` command line: a dispatcher whose subcommands come from installed packages."""

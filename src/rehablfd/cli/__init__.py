"""The ``rehab`` command line: thin subcommands that parse, load, call the library and print."""

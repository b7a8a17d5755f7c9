"""The subcommands of the ``lookahead`` CLI, one module each."""

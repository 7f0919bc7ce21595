"""One module per `quadgen` subcommand (see quadgen.cli)."""

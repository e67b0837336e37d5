"""One module per `sprayer` subcommand; each exposes `register(subparsers)`."""

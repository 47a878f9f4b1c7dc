//! `slopedem bench ...` subcommands.

"""Benchmarks, one module per ``benchmark`` subcommand, each with ``main(argv) -> int``.

Every module prints human-readable figures and, with ``--json``, one JSON line per result.
"""

"""One module per subcommand of ``parachute-glide``, each with ``build_parser()`` and
``main(argv=None) -> int`` (and ``run(argv=None)``, which returns what the command computed)."""

"""Command line of meshlevel (installed as the import package ``meshlevel_cli``)."""

"""Command line of meshlevel (installed as the import package ``meshlevel_cli``); its console script
starts in :mod:`meshlevel_cli.start`."""

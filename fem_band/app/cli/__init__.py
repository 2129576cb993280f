"""The command line ``fem-band``: :mod:`.main` builds the parser from the
sub-command modules and maps errors to exit statuses."""

"""The ``pbsensor`` command line (click), one small module per command."""

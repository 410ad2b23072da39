"""The hostile-input corpus of ``tests/test_hostile.py`` (issue 13).

``corpus.py`` holds the tables: the good file of every input *role* (``--scene``,
``--gcp``, ``INPUT`` ...), the hostile files of each role and of every role, the hostile
values of numeric and text options, the baseline arguments of each command, and
:func:`corpus.cases`, which crosses them with the commands of ``pbsensor.cli.main``'s
``COMMANDS`` (discovered, so a command added later is covered).  To extend it, add a
row to a table.
"""

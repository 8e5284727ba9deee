from texprep.cli import entry

entry()

from texprep.process import entry

entry()
